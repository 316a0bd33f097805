version: 1
source: bread_0001.mcap
frame_index: 0
cameras:
  camera_1:
    width: 640
    height: 480
    image: sim-scene.camera_1.png
    stamp_ns: 1845376353180
    points:
    - name: bread
      u_px: 277.69832576276656
      v_px: 307.9613453878378
    - name: goal
      u_px: 366.91882341737534
      v_px: 292.33041622029714
  camera_2:
    width: 640
    height: 480
    image: sim-scene.camera_2.png
    stamp_ns: 1845376353180
    points:
    - name: bread
      u_px: 288.08099652438676
      v_px: 285.4907839245822
    - name: goal
      u_px: 379.497788064611
      v_px: 325.90609415043156
