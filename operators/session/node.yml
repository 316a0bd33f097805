# Contract of the ff-session node.
id: ff-session
description: >
  A collection session split into episodes, with the cameras and the glove open throughout:
  countdown (the glove's baseline re-taken at its start, hand off the object), episode, reset,
  until FF_SESSION_EPISODES episodes not marked failed are kept. Keys from the operator's
  terminal (`feelforce collect` passes it), a serial pedal or button, or the `keys` input:
  space/enter/s/right arrow = next, r/left arrow = re-record, f = mark failed, p = pause the
  reset, q = quit. Cues are printed on the terminal and spoken (espeak-ng, when installed);
  after each episode one line: duration, frames per camera, missing and dropped messages, glove
  frames rejected, peak force, frames with a hand per camera (when a detector is wired). Writes <out>/session.yml (every session recorded into the folder).
  A source: it runs on the graph's clock.
inputs:
  keys: {type: any, doc: "Utf8 array of keys: next, rerecord, fail, pause, quit (or s, r, f, p, q)"}
  report: {type: feelforce-schemas `episode_report`, doc: "the recorder's report; its closing ends the session"}
  force: {type: feelforce-schemas `force`, doc: each episode's peak force}
  glove: {type: any, doc: "the glove's raw frames (their frames_rejected counter)"}
  hands: {type: feelforce-schemas `keypoints_2d`, doc: "a hand detector's keypoints (frame_id = camera): each episode's line says whether a hand was seen in both cameras"}
outputs:
  control: {type: feelforce-schemas `episode_control`, doc: "to ff-recorder's control: start (file <out>/<task>_<NNNN>.mcap, metadata calibration_sha256), stop, mark, discard, end"}
  rezero: {type: feelforce-schemas `tick`, doc: "to ff-glove-source's rezero, at each countdown's start"}
  stop: {type: feelforce-schemas `tick`, doc: "to the sources' stop: the session is over"}
  status: {type: Utf8 array, doc: "every cue and line printed (to ff-view's status)"}
env:
  FF_SESSION_TASK: {type: string, default: demonstration, doc: "names the files (<task>_<NNNN>.mcap) and goes into their metadata", range: "not empty"}
  FF_SESSION_OUT: {type: path, default: out/session, doc: "folder of the episodes and session.yml; numbering continues after episodes already there"}
  FF_SESSION_EPISODES: {type: int, default: 10, doc: episodes to keep (not marked failed), range: "1 to 100000"}
  FF_SESSION_EPISODE_S: {type: float, default: 30, doc: "0 = until next, or until the streams end", range: "0 to 1000000"}
  FF_SESSION_RESET_S: {type: float, default: 10, range: "0 to 1000000"}
  FF_SESSION_COUNTDOWN_S: {type: float, default: 3, doc: "0 = the first episode begins with the streams", range: "0 to 1000000"}
  FF_SESSION_TERMINAL: {type: path, doc: "a terminal for keys and feedback (feelforce collect passes its own)"}
  FF_SESSION_PEDAL: {type: path, doc: "a serial foot pedal or button; its bytes are keys"}
  FF_SESSION_PEDAL_BAUD: {type: int, default: 9600, range: "1200, 2400, 4800, 9600, 19200, 38400, 57600 or 115200"}
  FF_SESSION_SPEAK: {type: "auto | on | off", default: auto, doc: spoken cues with espeak-ng}
  FF_SESSION_CALIBRATION: {type: path, doc: "the camera calibration: its SHA-256 goes into every episode's metadata"}
