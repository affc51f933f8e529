hold:
  description: released 0.3 rad from the rig's zero, held at it
  duration: 3.0
  event_time: 0.0
