# tmrp_register_node parameters for tmrp_synthetic_publisher's camera pair (an Azure-Kinect-like rig).
# tests/test_params checks these against tmrp_ros.core.synthetic.
/**:
  ros__parameters:
    extrinsic:
      translation: [-0.032083429396152496, -0.0022053730208426714, 0.003883692668750882]
      rotation: [-0.04312013347289555, -0.000249340624875349, -0.0005806674292032856, 0.9990696946379012]
      direction: 'source_to_target'
