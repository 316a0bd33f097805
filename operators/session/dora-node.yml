# dora-hub node manifest of ff-session, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-session
namespace: feelforce
description: 'a collection session split into episodes: countdown, episode, reset; keys from a terminal, a pedal or messages; tells the recorder where episodes start and stop. A source: it produces on its own'
categories:
- recorder
keywords:
- session
- feelforce
runtime: rust
entrypoint: target/release/ff-session
build: cargo build --release --target-dir target --bin ff-session
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  force:
    type: feelforce/msg/v1/force
    required: false
    description: 'the glove''s force: each episode''s peak'
  glove:
    required: false
    description: 'the glove''s raw frames: their frames_rejected counter (any message)'
  hands:
    type: feelforce/msg/v1/keypoints_2d
    required: false
    description: 'a hand detector''s keypoints (frame_id = camera): whether a hand was seen in both cameras'
  keys:
    required: false
    description: Utf8 array of keys (next, rerecord, fail, pause, quit), e.g. from a pedal node (any message)
  report:
    type: feelforce/msg/v1/episode_report
    required: false
    description: the recorder's account of each episode
outputs:
  control:
    type: feelforce/msg/v1/episode_control
    description: to the recorder's control
  rezero:
    type: feelforce/msg/v1/tick
    description: 'to the glove''s rezero: at each countdown''s start (hand off the object)'
  status:
    description: every cue and line printed, as Utf8 (to ff-view's status) (any message)
  stop:
    type: feelforce/msg/v1/tick
    description: 'to the sources'' stop: the session is over'
env:
  FF_SESSION_CALIBRATION:
    type: string
    description: 'The camera calibration in use: its SHA-256 goes into every episode''s metadata; a path, relative to the dataflow''s folder'
  FF_SESSION_COUNTDOWN_S:
    type: float
    default: 3.0
    description: 'Countdown before each episode, seconds; the glove''s baseline is taken at its start (hand off the object). 0: the first episode begins with the streams'
  FF_SESSION_EPISODES:
    type: int
    default: 10
    description: Episodes to keep (not marked failed)
  FF_SESSION_EPISODE_S:
    type: float
    default: 30.0
    description: 'Length of an episode, seconds (0: until the operator says next or the streams end)'
  FF_SESSION_OUT:
    type: string
    default: out/session
    description: Folder of the episodes and `session.yml` (created; episodes already there are kept and numbering goes on after them); a path, relative to the dataflow's folder
  FF_SESSION_PEDAL:
    type: string
    description: 'A serial foot pedal or button: the bytes it sends are keys (`s`, `r`, `f`, `q`...); a path, relative to the dataflow''s folder'
  FF_SESSION_PEDAL_BAUD:
    type: int
    default: 9600
    description: The pedal's baud rate
  FF_SESSION_RESET_S:
    type: float
    default: 10.0
    description: Time between episodes to reset the scene, seconds
  FF_SESSION_SPEAK:
    type: string
    default: auto
    description: 'Spoken cues with espeak-ng: auto (when installed), on, off; one of: auto, on, off'
  FF_SESSION_TASK:
    type: string
    default: demonstration
    description: The task, in the episodes' file names (`<task>_<NNNN>.mcap`, spaces as `_`) and metadata
  FF_SESSION_TERMINAL:
    type: string
    description: A terminal for the keys and the feedback (`feelforce collect` passes its own); a path, relative to the dataflow's folder
types:
  feelforce/msg/v1/episode_control:
    arrow: Struct
    description: feelforce-schemas message kind `episode_control` (the `ff.kind` metadata key)
  feelforce/msg/v1/episode_report:
    arrow: Struct
    description: feelforce-schemas message kind `episode_report` (the `ff.kind` metadata key)
  feelforce/msg/v1/force:
    arrow: Struct
    description: feelforce-schemas message kind `force` (the `ff.kind` metadata key)
  feelforce/msg/v1/keypoints_2d:
    arrow: Struct
    description: feelforce-schemas message kind `keypoints_2d` (the `ff.kind` metadata key)
  feelforce/msg/v1/tick:
    arrow: Struct
    description: feelforce-schemas message kind `tick` (the `ff.kind` metadata key)
