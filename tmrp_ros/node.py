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
and counted). Kernels are compiled and warmed before anything is subscribed. Bad input drops that frame with a
throttled warning naming the problem and a counter; the node keeps running.
"""

from __future__ import annotations

import collections
import statistics
import threading
import time
from typing import TYPE_CHECKING, Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import CameraInfo, Image

from tmrp_ros import msgconv
from tmrp_ros.core import CameraModel, Registration, TmrpError, warm_up
from tmrp_ros.core.errors import CalibrationError, EncodingError, InputError
from tmrp_ros.memory import keep_large_allocations
from tmrp_ros.params import PARAMETERS, ParameterError, Settings, validate

if TYPE_CHECKING:
    from collections.abc import Callable

    from rclpy.parameter import Parameter

__all__ = ['RegisterNode', 'main', 'spin_node']

#: Parameters whose change needs a restart (they shape subscriptions and publishers).
RESTART_ONLY = ('channels', 'input_qos', 'output_qos', 'queue_size', 'use_tf', 'diagnostics_period')
_WARN_PERIOD_S = 5.0


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def qos_from_name(name: str, depth: int) -> QoSProfile:
    """sensor_data (best effort, matches every publisher), reliable or best_effort, keep-last ``depth``."""
    if name == 'sensor_data':
        profile = QoSProfile(
            history=qos_profile_sensor_data.history,
            depth=max(depth, qos_profile_sensor_data.depth),
            reliability=qos_profile_sensor_data.reliability,
            durability=qos_profile_sensor_data.durability,
        )
        return profile
    reliability = ReliabilityPolicy.RELIABLE if name == 'reliable' else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability)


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
        # -- parameters (one schema: tmrp_ros.params)
        for p in PARAMETERS:
            self.declare_parameter(p.name, p.default, ParameterDescriptor(description=p.description))
        self._settings: Settings = validate({p.name: self.get_parameter(p.name).value for p in PARAMETERS})
        self._pending_settings: Settings | None = None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        v = self._settings.values

        # -- counters and state shared with the worker
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._slot: _Frame | None = None
        self._stop = False
        self._dropped: collections.Counter[str] = collections.Counter()
        self._frames_in = 0
        self._frames_out = 0
        self._latency_ms: collections.deque[float] = collections.deque(maxlen=200)
        self._process_ms: collections.deque[float] = collections.deque(maxlen=200)
        self._out_times: collections.deque[float] = collections.deque(maxlen=200)
        self._depth_info: CameraInfo | None = None
        self._rgb_info: CameraInfo | None = None
        self._info_generation = 0
        self._pending: collections.OrderedDict[int, _Frame] = collections.OrderedDict()
        self._last_stamp_ns = -1
        self._registration: Registration | None = None
        self._reg_key: tuple[Any, ...] | None = None
        self._reg_built: tuple[Any, ...] | None = None  # (source, target, extrinsic, options) of _registration
        self._target_info: CameraInfo | None = None

        # -- kernels compiled (or loaded from numba's cache) before anything is subscribed
        t0 = time.monotonic()
        warm_up()
        self.get_logger().info(f'kernels ready in {time.monotonic() - t0:.1f} s')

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
        self._pub_depth = self.create_publisher(
            Image, 'depth_registered/image_rect', out_qos, qos_overriding_options=qo
        )
        self._pub_info = self.create_publisher(
            CameraInfo, 'depth_registered/camera_info', out_qos, qos_overriding_options=qo
        )
        self._pub_channels = {
            name: self.create_publisher(Image, f'{name}_registered/image', out_qos, qos_overriding_options=qo)
            for name in self._settings.channels
        }
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)

        # -- worker, then subscriptions
        self._worker = threading.Thread(target=self._work, name='tmrp_worker', daemon=True)
        self._worker.start()
        in_qos = qos_from_name(v['input_qos'], v['queue_size'])
        self._sub_depth = self.create_subscription(
            Image, 'depth/image_rect', self._on_depth, in_qos, qos_overriding_options=qo
        )
        self._sub_depth_info = self.create_subscription(
            CameraInfo, 'depth/camera_info', self._on_depth_info, in_qos, qos_overriding_options=qo
        )
        self._sub_rgb_info = self.create_subscription(
            CameraInfo, 'rgb/camera_info', self._on_rgb_info, in_qos, qos_overriding_options=qo
        )
        self._sub_channels = [
            self.create_subscription(
                Image, f'{name}/image', lambda m, n=name: self._on_channel(n, m), in_qos, qos_overriding_options=qo
            )
            for name in self._settings.channels
        ]
        self._diag_timer = self.create_timer(v['diagnostics_period'], self._publish_diagnostics)
        self._diag_last = (time.monotonic(), 0)
        self.get_logger().info(
            f'registering {self.resolve_topic_name("depth/image_rect")} into the RGB camera with method '
            f'{v["method"]}; channels: {list(self._settings.channels) or "none"}'
        )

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
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ executor-side callbacks
    def _has_subscribers(self) -> bool:
        if self._pub_depth.get_subscription_count() or self._pub_info.get_subscription_count():
            return True
        return any(p.get_subscription_count() for p in self._pub_channels.values())

    def _on_depth_info(self, msg: CameraInfo) -> None:
        with self._lock:
            old = self._depth_info
            if old is None or msgconv.camera_info_key(old) != msgconv.camera_info_key(msg):
                self._info_generation += 1
            self._depth_info = msg

    def _on_rgb_info(self, msg: CameraInfo) -> None:
        with self._lock:
            old = self._rgb_info
            if old is None or msgconv.camera_info_key(old) != msgconv.camera_info_key(msg):
                self._info_generation += 1
            self._rgb_info = msg

    def _on_depth(self, msg: Image) -> None:
        with self._lock:
            self._frames_in += 1
        if not self._has_subscribers():
            return
        self._offer(_stamp_ns(msg.header.stamp), depth=msg)

    def _on_channel(self, name: str, msg: Image) -> None:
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
                        self._dropped['incomplete'] += 1
                return
            del self._pending[stamp]
            for older in [s for s in self._pending if s < stamp]:
                if self._pending.pop(older).depth is not None:
                    self._dropped['incomplete'] += 1
            if self._slot is not None:
                self._dropped['superseded'] += 1
            self._slot = frame
            self._wake.notify()

    # ------------------------------------------------------------------ worker
    def _work(self) -> None:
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
                depth_info = self._depth_info
                rgb_info = self._rgb_info
                generation = self._info_generation
                settings = self._settings
            assert frame is not None
            assert frame.depth is not None
            try:
                self._process(frame, depth_info, rgb_info, generation, settings)
            except TmrpError as err:
                reason = (
                    'encoding'
                    if isinstance(err, EncodingError)
                    else 'calibration'
                    if isinstance(err, CalibrationError)
                    else 'parameters'
                    if isinstance(err, ParameterError)
                    else 'input'
                    if isinstance(err, InputError)
                    else 'error'
                )
                self._drop(reason, str(err))
            except Exception as err:
                self._drop('internal', f'{type(err).__name__}: {err}')

    def _drop(self, reason: str, text: str) -> None:
        with self._lock:
            self._dropped[reason] += 1
        self.get_logger().warning(f'dropped a frame ({reason}): {text}', throttle_duration_sec=_WARN_PERIOD_S)

    def _registration_for(
        self, depth_info: CameraInfo, rgb_info: CameraInfo, generation: int, settings: Settings
    ) -> Registration:
        # camera_infos unchanged, same parameters (the extrinsic may come from TF per frame): reuse
        key = (generation, settings.extrinsic, tuple(sorted(map(str, settings.values.items()))))
        if self._registration is not None and self._reg_key == key:
            return self._registration
        calibration = settings.values['calibration']
        source = CameraModel.from_camera_info(depth_info, calibration)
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
        msgconv.target_camera_info(info, rgb_info, target, calibration)
        self._target_info = info
        self._registration = reg
        self._reg_key = key
        self.get_logger().info(
            f'calibration set: {source.width}x{source.height} -> {target.width}x{target.height}, method {reg.method}'
        )
        return reg

    def _extrinsic_from_tf(self, depth_info: CameraInfo, rgb_info: CameraInfo, settings: Settings) -> Settings:
        """With use_tf, replace the parameter extrinsic by TF's rgb <- depth transform when it is available."""
        if self._tf_buffer is None:
            return settings
        try:
            import rclpy.time

            tf = self._tf_buffer.lookup_transform(
                rgb_info.header.frame_id,
                depth_info.header.frame_id,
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
        return validate(values)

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
        if depth_info is None or rgb_info is None:
            missing = ' and '.join(n for n, m in (('depth', depth_info), ('rgb', rgb_info)) if m is None)
            self._drop('no_camera_info', f'no {missing} camera_info received yet')
            return
        stamp = _stamp_ns(depth_msg.header.stamp)
        if stamp < self._last_stamp_ns:
            self._last_stamp_ns = stamp
            self._drop('time_backwards', 'depth stamp went backwards (bag loop?); re-syncing from the next frame')
            return
        self._last_stamp_ns = stamp
        if settings.values['use_tf']:
            settings = self._extrinsic_from_tf(depth_info, rgb_info, settings)
        reg = self._registration_for(depth_info, rgb_info, generation, settings)
        depth = msgconv.image_to_array(depth_msg, allowed=msgconv.DEPTH_ENCODINGS)
        channels = {name: msgconv.image_to_array(m) for name, m in frame.channels.items()}
        for name, arr in channels.items():
            if arr.ndim != 2:
                msg = f'channel {name!r} must be single-channel, got encoding {frame.channels[name].encoding}'
                raise EncodingError(msg)
        result = reg.register(depth, channels)
        out_depth = msgconv.convert_depth(result.depth, settings.values['output_encoding'])
        header = depth_msg.header
        if settings.values['use_rgb_timestamp']:
            header.stamp = rgb_info.header.stamp
        header.frame_id = rgb_info.header.frame_id
        img = Image()
        img.header = header
        msgconv.fill_image(img, out_depth)
        info = CameraInfo()
        assert self._target_info is not None
        msgconv.copy_camera_info(info, self._target_info)
        info.header = header
        self._pub_depth.publish(img)
        self._pub_info.publish(info)
        for name, arr in result.channels.items():
            cmsg = Image()
            cmsg.header = header
            enc_in = frame.channels[name].encoding
            msgconv.fill_image(cmsg, arr, enc_in if enc_in in msgconv.ENCODINGS else None)
            self._pub_channels[name].publish(cmsg)
        now_ns = self.get_clock().now().nanoseconds
        with self._lock:
            self._frames_out += 1
            self._process_ms.append(1000.0 * (time.perf_counter() - t_start))
            self._latency_ms.append((now_ns - _stamp_ns(header.stamp)) / 1e6)
            self._out_times.append(time.monotonic())

    # ------------------------------------------------------------------ diagnostics
    def stats(self) -> dict[str, Any]:
        """Counters and medians, as published on /diagnostics."""
        with self._lock:
            now = time.monotonic()
            recent = [t for t in self._out_times if now - t < 5.0]
            rate = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 1 and recent[-1] > recent[0] else 0.0
            return {
                'frames_in': self._frames_in,
                'frames_out': self._frames_out,
                'rate_hz': rate,
                'latency_ms_median': statistics.median(self._latency_ms) if self._latency_ms else float('nan'),
                'processing_ms_median': statistics.median(self._process_ms) if self._process_ms else float('nan'),
                'dropped_total': sum(self._dropped.values()),
                'dropped': dict(self._dropped),
            }

    def _publish_diagnostics(self) -> None:
        s = self.stats()
        status = DiagnosticStatus()
        status.name = f'{self.get_fully_qualified_name()}: registration'
        status.hardware_id = 'tmrp_ros'
        problems = {k: v for k, v in s['dropped'].items() if k != 'superseded'}
        if problems:
            status.level = DiagnosticStatus.WARN
            status.message = 'dropping frames: ' + ', '.join(f'{k} {v}' for k, v in sorted(problems.items()))
        elif s['frames_out'] == 0:
            status.level = DiagnosticStatus.WARN
            status.message = 'no frame registered yet'
        else:
            status.level = DiagnosticStatus.OK
            status.message = f'{s["rate_hz"]:.1f} Hz'
        values = [
            ('frames_in', s['frames_in']),
            ('frames_out', s['frames_out']),
            ('rate_hz', f'{s["rate_hz"]:.2f}'),
            ('latency_ms_median', f'{s["latency_ms_median"]:.1f}'),
            ('processing_ms_median', f'{s["processing_ms_median"]:.1f}'),
            ('dropped_total', s['dropped_total']),
        ] + [(f'dropped.{k}', v) for k, v in sorted(s['dropped'].items())]
        status.values = [KeyValue(key=k, value=str(val)) for k, val in values]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [status]
        self._pub_diag.publish(arr)

    def destroy_node(self) -> None:
        """Stop the worker, then the node."""
        with self._lock:
            self._stop = True
            self._wake.notify_all()
        self._worker.join(timeout=5.0)
        super().destroy_node()


def spin_node(factory: Callable[[], Node], name: str, args: list[str] | None = None) -> None:
    """
    Init rclpy, build the node, spin it until Ctrl-C or the context ends, then clean up (Humble-portable form).

    A TmrpError while building (bad parameters) prints one line and exits with status 2.
    """
    rclpy.init(args=args)
    node: Node | None = None
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except TmrpError as err:
        print(f'{name}: {err}')
        raise SystemExit(2) from None
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def main(args: list[str] | None = None) -> None:
    """Run the node until shutdown (Ctrl-C or the ROS context ending)."""
    keep_large_allocations()  # every frame moves image-sized buffers: keep them in the heap (tmrp_ros.memory)
    spin_node(RegisterNode, 'tmrp_register_node', args)


if __name__ == '__main__':
    main()
