# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
tmrp_register_node: registers depth (and channels in its raster) into the RGB camera, live.

A drop-in for depth_image_proc's register node. Subscribes (relative names, remap freely):
``depth/image_rect`` (16UC1 mm or 32FC1 m), ``depth/camera_info``, ``rgb/camera_info`` and, per configured channel
NAME, ``NAME/image``. Publishes ``depth_registered/image_rect``, ``depth_registered/camera_info`` and
``NAME_registered/image``, all with one header: frame_id of the RGB camera_info, stamp of the depth image (or of the
RGB camera_info with ``use_rgb_timestamp``). Status on ``/diagnostics``.

Threading: the executor thread only caches camera_infos and matches channels to depth by exact stamp; a worker
thread registers, with a latest-frame-wins hand-off (a frame still waiting when a newer one is complete is dropped
and counted); a frame that comes before the first camera_infos waits up to half a second for them. The configured method's kernels are compiled (or loaded from numba's cache) and warmed before anything
is subscribed, with progress lines; another method set at runtime compiles on a thread of its own while the previous
one keeps serving. Bad input drops that frame with a warning throttled per reason and a counter; the node keeps
running. With no input for a few seconds it warns, naming each topic it waits on and what each has received.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import threading
import time
from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from tmrp_ros.core import CameraModel, Registration, TmrpError, warm_up
from tmrp_ros.core.errors import CalibrationError, EncodingError, InputError
from tmrp_ros.core.registration import check_source_size
from tmrp_ros.process.memory import keep_large_allocations
from tmrp_ros.process.pinning import FramePinning
from tmrp_ros.process.threads import concurrent_launches_safe, configure_threading
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.compressed import message_to_array
from tmrp_ros.ros.diagnostics import NodeCounters, diagnostic_status
from tmrp_ros.ros.executable import spin_node, usage, wants_help
from tmrp_ros.ros.outputs import Outputs, qos_from_name
from tmrp_ros.ros.params import PARAMETERS, ParameterError, Settings, build_extrinsic, validate

if TYPE_CHECKING:
    from rclpy.parameter import Parameter

__all__ = ['RegisterNode', 'main', 'spin_node']

#: Parameters whose change needs a restart (they shape subscriptions and publishers).
RESTART_ONLY = (
    'channels',
    'input_qos',
    'output_qos',
    'queue_size',
    'use_tf',
    'diagnostics_period',
    'image_transport',
    'depth_image_transport',
    'channel_image_transport',
    'rgb_image_transport',
    'publish_points',
    'edge_guide',
)
_WARN_PERIOD_S = 5.0
#: Seconds without a registered frame after which the node says what it waits for (and again every period).
WAIT_WARN_S = 5.0
_INFO_GRACE_S = 0.5  # how long a frame waits for a camera_info that its image overtook
_DROP_REASONS = ((EncodingError, 'encoding'), (CalibrationError, 'calibration'), (ParameterError, 'parameters'),
                 (InputError, 'input'))  # fmt: skip


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class _Frame:
    """A depth image and the channel images with its stamp, waiting for the worker."""

    __slots__ = ('channels', 'depth', 'received')

    def __init__(self, depth: Image | None = None) -> None:
        self.depth = depth
        self.channels: dict[str, Image] = {}
        self.received = time.monotonic()


class RegisterNode(Node):
    """The registration node; see the module docstring for topics and behaviour."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare parameters, warm the kernels, then create publishers, subscriptions and the worker."""
        super().__init__('tmrp_register_node', **kwargs)
        # -- parameters (one schema: tmrp_ros.ros.params)
        # dynamic typing: a wrong type (queue_size:=abc) reaches our validation, which names the parameter, the value
        # and what is allowed, instead of failing inside rclpy
        for p in PARAMETERS:
            self.declare_parameter(
                p.name, p.default, ParameterDescriptor(description=p.description, dynamic_typing=True)
            )
        self._settings: Settings = validate({p.name: self.get_parameter(p.name).value for p in PARAMETERS})
        known = {p.name for p in PARAMETERS} | {'use_sim_time', 'start_type_description_service'}
        for name in sorted(getattr(self, '_parameter_overrides', {})):
            if name not in known and not name.startswith('qos_overrides.'):
                self.get_logger().warning(f'parameter {name!r} is not a parameter of this node (a typo?); ignored')
        self._pending_settings: Settings | None = None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        v = self._settings.values

        # -- counters and state shared with the worker
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._slot: _Frame | None = None
        self._stop = False
        self._counts = NodeCounters()  # under _lock
        self._depth_info: CameraInfo | None = None
        self._rgb_info: CameraInfo | None = None
        self._info_generation = 0
        self._pending: collections.OrderedDict[int, _Frame] = collections.OrderedDict()
        self._last_stamp_ns = -1
        self._registration: Registration | None = None
        self._reg_key: tuple[Any, ...] | None = None
        self._reg_built: tuple[Any, ...] | None = None  # (source, target, extrinsic, options) of _registration
        self._target_info: CameraInfo | None = None
        self._warned_at: dict[str, float] = {}  # drop reason -> last warning (monotonic)
        self._last_out = time.monotonic()

        # -- the configured method's kernels, compiled (or loaded from numba's cache) before anything is subscribed;
        # other methods compile on first use (see _on_set_parameters)
        self.get_logger().info(configure_threading(None))
        self._ready: set[str] = set()
        self._compiling: dict[str, threading.Thread] = {}
        self._serving = str(v['method'])
        self._background_ok = concurrent_launches_safe()  # two threads may launch kernels at once (not workqueue)
        seconds = self._warm(self._serving)
        self._ready.add(self._serving)
        self.get_logger().info(f'{self._serving} kernels ready in {seconds:.1f} s')
        if any(self._settings.transport(i) != 'raw' for i in ('depth', 'rgb', *self._settings.channels)):
            from tmrp_ros.ros.rvl import warm_up_rvl

            warm_up_rvl()  # the compressedDepth RVL codec, before the first compressed frame
        if v['publish_points']:
            from tmrp_ros.ros.points import warm_up_points

            warm_up_points()

        # -- optional TF
        self._tf_buffer: Any = None
        if v['use_tf']:
            try:
                import tf2_ros

                self._tf_buffer = tf2_ros.Buffer()
                self._tf_listener = tf2_ros.TransformListener(self._tf_buffer, self)
            except ImportError:
                self.get_logger().warning('use_tf is set but tf2_ros cannot be imported: using extrinsic.* parameters')

        # -- publishers
        out_qos = qos_from_name(v['output_qos'], max(1, v['queue_size']))
        # qos_overrides./<topic>.publisher.* / .subscription.* parameters refine these per topic (REP 2003 style)
        qo = QoSOverridingOptions.with_default_policies()
        self._outputs = Outputs(self, self._settings, out_qos, qo)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)

        # -- worker, then subscriptions; with pin_threads the worker pins its kernel threads per frame (process.pinning)
        self._pinning = FramePinning()
        self._worker = threading.Thread(target=self._work, name='tmrp_worker', daemon=True)
        self._worker.start()
        in_qos = qos_from_name(v['input_qos'], v['queue_size'])
        self._sub_depth = self.create_subscription(
            *self._input_type('depth', 'depth/image_rect'), self._on_depth, in_qos, qos_overriding_options=qo
        )
        self._sub_depth_info = self.create_subscription(
            CameraInfo, 'depth/camera_info', self._on_depth_info, in_qos, qos_overriding_options=qo
        )
        self._sub_rgb_info = self.create_subscription(
            CameraInfo, 'rgb/camera_info', self._on_rgb_info, in_qos, qos_overriding_options=qo
        )
        self._sub_channels = [
            self.create_subscription(
                *self._input_type(name, f'{name}/image'),
                lambda m, n=name: self._on_channel(n, m),
                in_qos,
                qos_overriding_options=qo,
            )
            for name in self._settings.channels
        ]
        self._rgb_images: collections.deque[tuple[int, Any]] = collections.deque(maxlen=max(4, 2 * v['queue_size']))
        self._sub_rgb = (
            self.create_subscription(
                *self._input_type('rgb', 'rgb/image_rect_color'), self._on_rgb_image, in_qos, qos_overriding_options=qo
            )
            if v['publish_points'] or v['edge_guide'] == 'rgb'
            else None
        )
        self._diag_timer = self.create_timer(v['diagnostics_period'], self._publish_diagnostics)
        self._last_out = time.monotonic()  # the wait for input starts now, not before the kernels were ready
        self._wait_timer = self.create_timer(WAIT_WARN_S, self._check_waiting)
        self._diag_last = (time.monotonic(), 0)
        self.get_logger().info(
            f'registering {self.resolve_topic_name(self._input_type("depth", "depth/image_rect")[1])} into the RGB '
            f'camera with method {v["method"]}; channels: {list(self._settings.channels) or "none"}'
        )

    def _warm(self, method: str) -> float:
        """Compile (or load) what this node's frames run: the method, with or without channels, their interpolations."""
        modes = tuple(sorted(set(self._settings.interpolation.values()))) or ('linear',)
        channels = bool(self._settings.channels)
        guide = self._settings.values['edge_guide'] == 'rgb'
        return warm_up((method,), progress=self._log_info, channels=channels, interpolations=modes, guide=guide)

    def _input_type(self, image_input: str, topic: str) -> tuple[type, str]:
        """The message type and topic of an image input by its transport (image_transport's subtopic names)."""
        transport = self._settings.transport(image_input)
        if transport == 'raw':
            return Image, topic
        return CompressedImage, f'{topic}/{transport}'

    def _input_topics(self) -> list[tuple[str, str]]:
        """(counter key, topic) of every input, as subscribed."""
        v = self._settings.values
        topics = [('depth', self._input_type('depth', 'depth/image_rect')[1])]
        if not v['depth_camera_info_url']:
            topics.append(('depth_info', 'depth/camera_info'))
        if not v['rgb_camera_info_url']:
            topics.append(('rgb_info', 'rgb/camera_info'))
        topics += [(f'channel:{n}', self._input_type(n, f'{n}/image')[1]) for n in self._settings.channels]
        if v['publish_points'] or v['edge_guide'] == 'rgb':
            topics.append(('rgb_image', self._input_type('rgb', 'rgb/image_rect_color')[1]))
        return topics

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list[Parameter[Any]]) -> SetParametersResult:
        values = dict(self._settings.values if self._pending_settings is None else self._pending_settings.values)
        for p in params:
            if p.name not in values:  # use_sim_time, qos_overrides.*: rclpy's own
                continue
            if p.name in RESTART_ONLY and p.value != values.get(p.name):
                return SetParametersResult(successful=False, reason=f'{p.name} takes effect only at startup')
            values[p.name] = p.value
        try:
            settings = validate(values)
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        with self._lock:
            self._pending_settings = settings
        self._compile_in_background(str(settings.values['method']))
        return SetParametersResult(successful=True)

    def _log_info(self, text: str) -> None:
        self.get_logger().info(text)

    def _compile_in_background(self, method: str) -> None:
        """Compile a method's kernels on a thread of its own; the worker keeps serving the last ready method."""
        with self._lock:
            if method in self._ready or method in self._compiling:
                return
            if not self._background_ok:  # workqueue layer: the worker compiles it on its next frame instead
                return

            def run() -> None:
                try:
                    seconds = self._warm(method)
                except Exception as err:  # a compile failure must not take the node down
                    with self._lock:
                        self._compiling.pop(method, None)  # a later set of the parameter tries again
                    self.get_logger().error(f'compiling {method} failed: {type(err).__name__}: {err}')
                    return
                with self._lock:
                    self._ready.add(method)
                    self._compiling.pop(method, None)
                self.get_logger().info(f'{method} kernels ready in {seconds:.1f} s: switching to {method}')

            thread = threading.Thread(target=run, name=f'tmrp_compile_{method}', daemon=True)
            self._compiling[method] = thread
        self.get_logger().info(f'method {method}: compiling its kernels; {self._serving} serves until they are ready')
        thread.start()

    def _settings_in_use(self, settings: Settings) -> Settings:
        """The settings a frame runs with: the requested ones, or with the last ready method while one compiles."""
        method = str(settings.values['method'])
        with self._lock:
            ready = method in self._ready
        if not ready and not self._background_ok:
            self.get_logger().info(f'method {method}: compiling its kernels on the worker (workqueue threading layer)')
            self._warm(method)
            with self._lock:
                self._ready.add(method)
            ready = True
        if ready:
            self._serving = method
            return settings
        # validated already: only the method differs (no second read of the calibration files)
        return dataclasses.replace(settings, values={**settings.values, 'method': self._serving})

    # ------------------------------------------------------------------ executor-side callbacks
    def _has_subscribers(self) -> bool:
        return self._outputs.has_subscribers()

    def _on_depth_info(self, msg: CameraInfo) -> None:
        with self._lock:
            self._counts.received['depth_info'] += 1
            old = self._depth_info
            if old is None or msgconv.camera_info_key(old) != msgconv.camera_info_key(msg):
                self._info_generation += 1
            self._depth_info = msg
            self._wake.notify_all()  # a worker waiting for the first camera_info

    def _on_rgb_info(self, msg: CameraInfo) -> None:
        with self._lock:
            self._counts.received['rgb_info'] += 1
            old = self._rgb_info
            if old is None or msgconv.camera_info_key(old) != msgconv.camera_info_key(msg):
                self._info_generation += 1
            self._rgb_info = msg
            self._wake.notify_all()

    def _on_depth(self, msg: Image) -> None:
        lazy = not self._has_subscribers()
        with self._lock:
            self._counts.frames_in += 1
            self._counts.received['depth'] += 1
            self._counts.skipped_no_subscriber += lazy
        if not lazy:
            self._offer(_stamp_ns(msg.header.stamp), depth=msg)

    def _on_rgb_image(self, msg: Any) -> None:
        with self._lock:
            self._counts.received['rgb_image'] += 1
            self._rgb_images.append((_stamp_ns(msg.header.stamp), msg))
            self._wake.notify_all()  # a worker waiting for the RGB image of its frame

    def _on_channel(self, name: str, msg: Image) -> None:
        with self._lock:
            self._counts.received[f'channel:{name}'] += 1
        if not self._has_subscribers():
            return
        self._offer(_stamp_ns(msg.header.stamp), channel=(name, msg))

    def _offer(self, stamp: int, depth: Image | None = None, channel: tuple[str, Image] | None = None) -> None:
        """Match depth and channels by exact stamp; hand complete frames to the worker (latest wins)."""
        with self._lock:
            frame = self._pending.get(stamp)
            if frame is None:
                frame = _Frame()
                self._pending[stamp] = frame
            if depth is not None:
                frame.depth = depth
            if channel is not None:
                frame.channels[channel[0]] = channel[1]
            if frame.depth is None or len(frame.channels) < len(self._settings.channels):
                while len(self._pending) > max(2, 2 * self._settings.values['queue_size']):
                    _, old = self._pending.popitem(last=False)
                    if old.depth is not None:
                        self._counts.dropped['incomplete'] += 1
                return
            del self._pending[stamp]
            for older in [s for s in self._pending if s < stamp]:
                if self._pending.pop(older).depth is not None:
                    self._counts.dropped['incomplete'] += 1
            if self._slot is not None:
                self._counts.dropped['superseded'] += 1
            self._slot = frame
            self._wake.notify()

    # ------------------------------------------------------------------ worker
    def _work(self) -> None:
        if self._settings.values['pin_threads']:
            self._pinning.prepare()  # this thread's kernel threads (libgomp keeps a pool per calling thread)
            self.get_logger().info(f'kernel threads pinned per frame: {self._pinning.state}')
        while True:
            with self._lock:
                while self._slot is None and not self._stop:
                    self._wake.wait(0.5)
                if self._stop:
                    return
                frame = self._slot
                self._slot = None
                if self._pending_settings is not None:
                    self._settings = self._pending_settings
                    self._pending_settings = None
                    self._reg_key = None  # options may have changed: rebuild on this frame
                # a driver may publish the image before its camera_info (separate topics, any order): the first
                # frame waits a moment for it, unless a newer frame comes
                deadline = time.monotonic() + _INFO_GRACE_S
                while self._infos_missing() and self._slot is None and not self._stop and time.monotonic() < deadline:
                    self._wake.wait(0.02)
                depth_info = self._depth_info
                rgb_info = self._rgb_info
                generation = self._info_generation
                settings = self._settings
            assert frame is not None
            assert frame.depth is not None
            try:
                self._process(frame, depth_info, rgb_info, generation, settings)
            except TmrpError as err:
                self._drop(next((r for t, r in _DROP_REASONS if isinstance(err, t)), 'error'), str(err))
            except Exception as err:
                self._drop('internal', f'{type(err).__name__}: {err}')

    def _infos_missing(self) -> bool:
        """Whether a camera_info the settings need has not come yet (call with the lock held)."""
        s = self._settings
        need_depth = self._depth_info is None and s.depth_calibration is None
        return need_depth or (self._rgb_info is None and s.rgb_calibration is None)

    def _drop(self, reason: str, text: str) -> None:
        """Count a dropped frame; warn at most once per _WARN_PERIOD_S for each reason (rclpy throttles per call site)."""
        self._count(self._counts.dropped, reason, f'dropped a frame ({reason}, {{n}} so far): {text}')

    def _degrade(self, reason: str, text: str) -> None:
        """Count a frame published without something it should have had (no guide, no points); warn as _drop."""
        self._count(
            self._counts.degraded, reason, f'published a frame without its best ({reason}, {{n}} so far): {text}'
        )

    def _count(self, counter: collections.Counter[str], reason: str, warning: str) -> None:
        now = time.monotonic()
        with self._lock:
            counter[reason] += 1
            count = counter[reason]
            due = now - self._warned_at.get(reason, -float('inf')) >= _WARN_PERIOD_S
            if due:
                self._warned_at[reason] = now
        if due:
            self.get_logger().warning(warning.format(n=count))

    def _check_waiting(self) -> None:
        """After WAIT_WARN_S without a registered frame, say which topics the node waits on and what they got."""
        with self._lock:
            idle = time.monotonic() - self._last_out
            received = dict(self._counts.received)
            drops = ', '.join(f'{k} {n}' for k, n in sorted(self._counts.dropped.items()))
        if idle < WAIT_WARN_S:
            return
        if not self._has_subscribers():
            self.get_logger().info(
                f'no subscriber on {self.resolve_topic_name("depth_registered/image_rect")} or the other outputs: '
                'not registering (it starts when one subscribes)',
                throttle_duration_sec=60.0,
            )
            return
        parts = [f'{self.resolve_topic_name(t)} ({received.get(k, 0)} received)' for k, t in self._input_topics()]
        self.get_logger().warning(
            f'no frame registered for {idle:.0f} s; waiting on '
            + ', '.join(parts)
            + (f'; dropped: {drops}' if drops else '')
        )

    def _registration_for(
        self, depth_info: CameraInfo | None, rgb_info: CameraInfo | None, generation: int, settings: Settings
    ) -> Registration:
        # camera_infos unchanged, same parameters (the extrinsic may come from TF per frame): reuse
        key = (generation, settings.extrinsic, tuple(sorted(map(str, settings.values.items()))))
        if self._registration is not None and self._reg_key == key:
            return self._registration
        calibration = settings.values['calibration']
        if settings.depth_calibration is not None:
            source = settings.depth_calibration
        else:
            assert depth_info is not None
            # a camera_info may claim any size: refuse absurd ones before a ray table is built for them
            check_source_size(int(depth_info.height), int(depth_info.width), settings.values['max_source_pixels'])
            source = CameraModel.from_camera_info(depth_info, calibration)
        if settings.rgb_calibration is not None:
            rgb = settings.rgb_calibration
        else:
            assert rgb_info is not None
            rgb = CameraModel.from_camera_info(rgb_info, calibration)
        target = settings.target_model(rgb)
        extrinsic = settings.extrinsic
        options = settings.registration_options
        built = (source, target, extrinsic, options)
        if self._registration is not None and self._reg_built == built:
            self._reg_key = key  # e.g. a camera_info re-sent with another frame_id but the same calibration
            return self._registration
        reg = Registration(source, target, extrinsic, **options)
        self._reg_built = built
        info = CameraInfo()
        if settings.rgb_calibration is not None:
            msgconv.fill_camera_info(info, target)
        else:
            msgconv.target_camera_info(info, rgb_info, target, calibration)
        self._target_info = info
        self._registration = reg
        self._reg_key = key
        self.get_logger().info(
            f'calibration set: {source.width}x{source.height} -> {target.width}x{target.height}, method {reg.method}'
        )
        return reg

    def _extrinsic_from_tf(self, depth_frame: str, rgb_frame: str, settings: Settings) -> Settings:
        """With use_tf, replace the parameter extrinsic by TF's rgb <- depth transform when it is available."""
        if self._tf_buffer is None:
            return settings
        try:
            import rclpy.time

            tf = self._tf_buffer.lookup_transform(
                rgb_frame,
                depth_frame,
                rclpy.time.Time(),
                timeout=rclpy.duration.Duration(seconds=0.05),
            )
        except Exception as err:
            self.get_logger().warning(
                f'TF lookup failed, using extrinsic.* parameters: {err}', throttle_duration_sec=_WARN_PERIOD_S
            )
            return settings
        tr, q = tf.transform.translation, tf.transform.rotation
        values = dict(settings.values)
        values.update(
            {
                'extrinsic.translation': [tr.x, tr.y, tr.z],
                'extrinsic.rotation': [q.x, q.y, q.z, q.w],
                'extrinsic.rpy': [0.0],
                'extrinsic.matrix': [0.0],
                'extrinsic.direction': 'source_to_target',
            }
        )
        # per frame: only the extrinsic changes, so no full validation (which reads the calibration files again)
        return dataclasses.replace(settings, values=values, extrinsic=build_extrinsic(values))

    def _process(
        self,
        frame: _Frame,
        depth_info: CameraInfo | None,
        rgb_info: CameraInfo | None,
        generation: int,
        settings: Settings,
    ) -> None:
        t_start = time.perf_counter()
        depth_msg = frame.depth
        assert depth_msg is not None
        settings = self._settings_in_use(settings)
        need_depth = depth_info is None and settings.depth_calibration is None
        need_rgb = rgb_info is None and settings.rgb_calibration is None
        if need_depth or need_rgb:
            missing = ' and '.join(n for n, m in (('depth', need_depth), ('rgb', need_rgb)) if m)
            self._drop('no_camera_info', f'no {missing} camera_info received yet')
            return
        stamp = _stamp_ns(depth_msg.header.stamp)
        if stamp < self._last_stamp_ns:
            self._last_stamp_ns = stamp
            self._drop('time_backwards', 'depth stamp went backwards (bag loop?); re-syncing from the next frame')
            return
        self._last_stamp_ns = stamp
        rgb_frame = rgb_info.header.frame_id if rgb_info is not None else settings.values['rgb_frame_id']
        if settings.values['use_tf']:
            settings = self._extrinsic_from_tf(depth_msg.header.frame_id, rgb_frame, settings)
        reg = self._registration_for(depth_info, rgb_info, generation, settings)
        limit = settings.values['max_source_pixels']
        t_decode = time.perf_counter()
        depth, _ = message_to_array(depth_msg, depth=True, max_pixels=limit)
        decoded = {name: message_to_array(m, depth=False, max_pixels=limit) for name, m in frame.channels.items()}
        channels = {name: arr for name, (arr, _) in decoded.items()}
        for name, arr in channels.items():
            if arr.ndim != 2:
                msg = f'channel {name!r} must be single-channel, got encoding {decoded[name][1]}'
                raise EncodingError(msg)
        guided = settings.values['edge_guide'] == 'rgb' and reg.method == 'zbuffer'  # the guide moves zbuffer's edges
        guide = self._guide_for(stamp, settings, reg.target) if guided else None
        t_register = time.perf_counter()
        out = self._outputs.depth_buffer(reg.target.height, reg.target.width, depth.dtype.newbyteorder('='), settings)
        pin = self._pinning.frame() if settings.values['pin_threads'] else contextlib.nullcontext()
        with pin:
            result = reg.register(depth, channels, guide=guide, out=out)  # out: the message's bytes (no copy per frame)
        t_publish = time.perf_counter()
        header = depth_msg.header
        if settings.values['use_rgb_timestamp'] and rgb_info is not None:
            header.stamp = rgb_info.header.stamp
        header.frame_id = rgb_frame
        assert self._target_info is not None
        self._outputs.publish(header, result, settings, self._target_info, {n: e for n, (_, e) in decoded.items()})
        if self._outputs.wants_points():
            self._publish_points(header, stamp, reg.target, result.depth, settings)
        now_ns = self.get_clock().now().nanoseconds
        t_end = time.perf_counter()
        with self._lock:
            stages = (t_register - t_decode, t_publish - t_register, t_end - t_publish)
            self._last_out = time.monotonic()
            self._counts.frame_out(t_end - t_start, stages, (now_ns - _stamp_ns(header.stamp)) / 1e6, self._last_out)

    def _rgb_near(self, stamp: int, max_offset_s: float) -> Any:
        """The RGB image nearest the depth stamp within max_offset_s (waiting up to that long for it), or None."""
        offset_ns = int(max_offset_s * 1e9)
        deadline = time.monotonic() + max_offset_s + 0.05
        with self._lock:
            while True:
                near = [(abs(s - stamp), m) for s, m in self._rgb_images if abs(s - stamp) <= offset_ns]
                later = any(s > stamp + offset_ns for s, _ in self._rgb_images)
                left = deadline - time.monotonic()
                if near or later or left <= 0 or self._stop:
                    break
                self._wake.wait(left)
        return min(near, key=lambda item: item[0])[1] if near else None

    def _guide_for(self, stamp: int, settings: Settings, target: CameraModel) -> Any:
        """The guide image of a frame (edge_guide rgb): uint8 RGB, BGR or mono of the target's size, or None."""
        rgb_msg = self._rgb_near(stamp, settings.values['guide_max_offset'])
        if rgb_msg is None:
            self._degrade('unguided_no_rgb', 'no RGB image within guide_max_offset of the depth stamp: unguided')
            return None
        try:
            rgb, encoding = message_to_array(rgb_msg, depth=False, max_pixels=settings.values['max_target_pixels'])
        except TmrpError as err:
            self._degrade('unguided_bad_rgb', f'the RGB image is unusable as a guide ({err}): unguided')
            return None
        if rgb.dtype.name != 'uint8' or rgb.shape[:2] != (target.height, target.width):
            why = f'{encoding} {rgb.shape[1]}x{rgb.shape[0]}, the registration is {target.width}x{target.height}'
            self._degrade('unguided_bad_rgb', f'the RGB guide must be 8-bit of the target size, got {why}: unguided')
            return None
        return rgb if rgb.ndim == 2 else rgb[..., :3]

    def _publish_points(self, header: Any, stamp: int, target: CameraModel, depth: Any, settings: Settings) -> None:
        """The cloud of a frame with the RGB image nearest its depth stamp (waiting up to rgb_max_offset for it)."""
        rgb_msg = self._rgb_near(stamp, settings.values['rgb_max_offset'])
        if rgb_msg is None:
            self._degrade('points_no_rgb', 'no RGB image within rgb_max_offset of the depth stamp: no points')
            return
        rgb, encoding = message_to_array(rgb_msg, depth=False, max_pixels=settings.values['max_target_pixels'])
        self._outputs.publish_points(header, target, depth, rgb, encoding, settings.values['points_organized'])

    # ------------------------------------------------------------------ diagnostics
    def stats(self) -> dict[str, Any]:
        """Counters and medians, as published on /diagnostics."""
        with self._lock:
            return self._counts.snapshot(time.monotonic())

    def _publish_diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [diagnostic_status(self.stats(), f'{self.get_fully_qualified_name()}: registration')]
        self._pub_diag.publish(arr)

    def destroy_node(self) -> None:
        """Stop the worker, then the node (also after a constructor that failed half way)."""
        lock = getattr(self, '_lock', None)
        if lock is not None:
            with lock:
                self._stop = True
                self._wake.notify_all()
            worker = getattr(self, '_worker', None)
            if worker is not None and worker.is_alive():
                worker.join(timeout=5.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Run the node until shutdown (Ctrl-C or the ROS context ending); --help prints its parameters."""
    if wants_help(args):
        summary = '\n\n'.join((__doc__ or '').strip().split('\n\n')[:2]).split(': ', 1)[-1]
        print(usage('tmrp_register_node', summary, PARAMETERS))
        return
    keep_large_allocations()  # image-sized buffers stay in the heap, in every thread (first: before threads start)
    configure_threading()  # before numba starts its threads (tmrp_ros.process.threads)
    spin_node(RegisterNode, 'tmrp_register_node', args)


if __name__ == '__main__':
    main()
