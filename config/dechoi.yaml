# Node parameters (loadable with --ros-args --params-file config/dechoi.yaml).
/**:
  ros__parameters:
    namespace: /dechoi
    fps: 30
    window: 120
