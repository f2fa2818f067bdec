# tmrp_ros: every parameter of tmrp_register_node (and of tmrp_bag register), with its default.
# Load with: --ros-args --params-file config/tmrp_ros.yaml
/**:
  ros__parameters:
    # Depth of the input subscriptions and of the exact-time match of channels to depth.
    queue_size: 5
    # Stamp outputs with the RGB camera_info stamp instead of the depth stamp.
    use_rgb_timestamp: false
    # zbuffer (nearest surface, discontinuity guard), tmrp (the paper), splat (one point per pixel), k4a (the Azure
    # Kinect SDK). A method other than the one the node started with compiles in the background on first use (the
    # previous one keeps serving until it is ready). (zbuffer | tmrp | splat | k4a)
    method: 'zbuffer'
    # TMRP's reference filter (method tmrp only). (min | max | none)
    filter: 'min'
    # zbuffer: skip triangles with (z_max - z_min) > ratio * z_min.
    discontinuity_ratio: 0.05
    # zbuffer: every valid depth sample also owns its footprint (half a source pixel beyond silhouettes, gaps and
    # the border; lone samples, one-pixel cables); the mesh alone when false.
    edge_completion: true
    # rgb: subscribe rgb/image_rect_color and let its colours decide the pixels within half a source pixel of each
    # registered depth edge (foreground or background side), with method zbuffer; none: unguided. (none | rgb)
    edge_guide: 'none'
    # edge_guide rgb: seconds between the depth stamp and the nearest RGB image still used (0: exact only); a frame
    # without one is published unguided and counted (unguided_no_rgb).
    guide_max_offset: 0.02
    # Source depths at or below this are invalid, metres.
    depth_min: 0.0
    # Source depths at or above this are invalid, metres; 0 means no limit.
    depth_max: 0.0
    # Extra channels in the depth raster: each NAME subscribes NAME/image and publishes NAME_registered/image. [''] means none.
    channels: ['']
    # linear or nearest per entry of channels (labels: nearest); [''] means all linear.
    channel_interpolation: ['']
    # rectified: use P (image_rect, like depth_image_proc); raw: use K and D. (rectified | raw)
    calibration: 'rectified'
    # file:// URL of a camera_calibration YAML for the depth camera, used instead of depth/camera_info (for drivers
    # that publish none or a wrong one); '' uses the topic.
    depth_camera_info_url: ''
    # file:// URL of a camera_calibration YAML for the RGB camera, used instead of rgb/camera_info; '' uses the topic.
    rgb_camera_info_url: ''
    # frame_id of the outputs when rgb_camera_info_url is set and no rgb/camera_info arrives (otherwise the
    # camera_info names the frame).
    rgb_frame_id: 'rgb_camera_optical_frame'
    # same as the input, or 16UC1 (mm) or 32FC1 (m). (same | 16UC1 | 32FC1)
    output_encoding: 'same'
    # QoS of the inputs: sensor_data (best effort, matches every publisher), reliable or best_effort. (sensor_data | reliable | best_effort)
    input_qos: 'sensor_data'
    # QoS of the outputs (reliable is the system default). (sensor_data | reliable | best_effort)
    output_qos: 'reliable'
    # Output width; 0 takes the RGB camera_info width (times target_scale).
    target_width: 0
    # Output height; 0 takes the RGB camera_info height (times target_scale).
    target_height: 0
    # Scale of the output against the RGB camera_info size (when no width is set).
    target_scale: 1.0
    # Refuse outputs larger than this many pixels.
    max_target_pixels: 50000000
    # Refuse depth camera_infos that claim more pixels than this (checked before anything is allocated).
    max_source_pixels: 8000000
    # Look the extrinsic up in TF (rgb frame <- depth frame) when tf2_ros can be imported; the extrinsic.* parameters are the fallback.
    use_tf: false
    # Seconds between /diagnostics messages.
    diagnostics_period: 1.0
    # For each frame, pin the registering thread and numba's worker threads to a CPU each (Linux, numba's OpenMP
    # layer; free again between frames): on a virtual machine a frame after an idle gap otherwise runs both on one vCPU.
    # Off by default: with the consumers on the same cores it can starve their DDS receive (README).
    pin_threads: false
    # How image inputs arrive (image_transport): raw, or compressed (depth subscribes <topic>/compressedDepth,
    # channels and the RGB image <topic>/compressed). (raw | compressed)
    image_transport: 'raw'
    # Transport of depth/image_rect only: '' (image_transport), raw or compressed (compressedDepth, PNG or RVL).
    depth_image_transport: ''
    # Transport per entry of channels: raw, compressed (PNG/JPEG) or compressedDepth; [''] means image_transport.
    channel_image_transport: ['']
    # Transport of rgb/image_rect_color (for points): '' (image_transport), raw or compressed.
    rgb_image_transport: ''
    compressed_depth:
      # Codec of depth_registered/image_rect/compressedDepth (published, lazily, beside the raw output). (png | rvl)
      format: 'png'
      # PNG compression level, 0-9 (compressedDepth output).
      png_level: 3
      # compressedDepth output: 16UC1 values above it (metres) become 0, 32FC1 ones at or above it invalid.
      depth_max: 10.0
      # compressedDepth output of 32FC1: the depth (m) at which the inverse-depth step is 1 m.
      depth_quantization: 100.0
    # Subscribe rgb/image_rect_color and publish depth_registered/points (PointCloud2 x, y, z, rgb in the RGB
    # optical frame, as depth_image_proc point_cloud_xyzrgb), lazily.
    publish_points: false
    # points: height x width with NaN where invalid, or one row of valid points.
    points_organized: true
    # points: seconds between the depth stamp and the nearest RGB image stamp still matched (0: exact only).
    rgb_max_offset: 0.02
    extrinsic:
      # Translation of the extrinsic, metres.
      translation: [0.0, 0.0, 0.0]
      # Rotation of the extrinsic as a quaternion (x, y, z, w).
      rotation: [0.0, 0.0, 0.0, 1.0]
      # Instead of rotation: roll, pitch, yaw in radians ([0.0] means unused).
      rpy: [0.0]
      # Instead of translation + rotation: 16 doubles, row-major 4x4 ([0.0] means unused).
      matrix: [0.0]
      # source_to_target: the extrinsic maps depth-frame points into the RGB frame; target_to_source: the opposite (as in the paper eq. 1). (source_to_target | target_to_source)
      direction: 'source_to_target'
