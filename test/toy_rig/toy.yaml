toy_node:
  ros__parameters:
    sensor_rate: 500.0
    model:
      J: 0.01
      b: 0.02
      c: 0.1
      k: 0.05
      start_angle: 0.3
