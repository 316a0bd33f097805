# Contract of the ff-recorder node.
id: ff-recorder
description: >
  Writes every input it is wired to into one MCAP file (one channel per input); wired to a
  collection session (`control` from ff-session, FF_RECORDER_PATH unset), one file per episode.
inputs:
  control:
    type: feelforce-schemas `episode_control` (ff-session)
    note: >
      start / stop / mark / discard / end of an episode. An episode holds the messages captured
      (stamp_ns) from its start to its stop, whatever order they arrive in: messages wait in a
      pre-roll (FF_RECORDER_PREROLL_S) for a start; after a stop the file takes stragglers until
      every input sent one captured after it (or FF_RECORDER_SETTLE_S), then the episode is
      reported `recorded`; the file stays open for marks and closes (metadata record
      `feelforce.episode`: task, episode, marks, start_ns, end_ns, the session's entries) at the
      next start or the end (`kept`). `end`, or the session ending, ends the recorder; so does
      every recorded input closing.
  "*":
    type: any Arrow array (usually a feelforce-schemas message)
    note: >
      Give every input `queue_policy: backpressure` and a queue that covers a burst
      (64 for 30 fps images, 1000 for 100-200 Hz sensors). Gaps in a sender's `seq` and
      drops dora reports are counted and logged; the counts are written to the file as the
      MCAP metadata record `feelforce.recorder` (`<input>.received`, `<input>.missing`, `<input>.dropped`,
      `final`): at each sync (`final` false, `synced_log_ns`) and at the end (`final` true); the
      last one in the file holds the counts.
outputs:
  report:
    type: feelforce-schemas `episode_report`
    note: >
      one row per input (received, missing, dropped); keys episode, path, status (recorded,
      kept, discarded), start_ns, end_ns. Sessions: each episode's. With FF_RECORDER_PATH:
      `recording` at each sync and `kept` once the file is closed; wire it to ff-estop's
      `recorder` input so that a recorder that fails or dies (the report closes without `kept`)
      stops the arm.
file_format:
  channel_topic: the input id
  message_encoding: arrow.ipc   # a self-contained Arrow IPC stream, one column `data`
  schema_encoding: arrow.ipc.schema
  metadata: 'JSON in the IPC schema metadata key `ff.meta`, tagged by type ({"stamp_ns": {"int": 5}})'
  log_time: "receive time, ns since the UNIX epoch (in-process runs: the simulated clock)"
  publish_time: "the sender's timestamp, ns (dora: since the UNIX epoch; in-process: the simulated clock)"
  foxglove: >
    with FF_RECORDER_FOXGLOVE (on by default), every input also as Foxglove's messages on
    `foxglove/...` channels (protobuf with the schema in the file, or JSON with a JSON schema;
    the table is in libs/foxglove/src/lib.rs): `foxglove/<input>/image` (RawImage /
    CompressedImage), `foxglove/<camera>/calibration` and `foxglove/tf_static` from
    FF_RECORDER_CALIBRATION, `foxglove/tf` (base -> ee, targets), `foxglove/<input>/pose`,
    `foxglove/<camera>/<input>` (ImageAnnotations), `foxglove/<input>/points` and `/tracks`
    (SceneUpdate), `foxglove/<input>/log` (Log), `foxglove/<input>/plot` (JSON)
env:
  FF_RECORDER_PATH: {type: path, doc: "output file; unset with a session's control (each episode's file comes from it)"}
  FF_RECORDER_OVERWRITE: {type: bool, default: false, doc: replace an existing file}
  FF_RECORDER_FOXGLOVE: {type: bool, default: true, doc: "also write every input as Foxglove's messages (foxglove/... channels); false: Arrow only"}
  FF_RECORDER_CALIBRATION: {type: path, doc: "the cameras' calibration YAML: their calibration and poses for Foxglove, once at the start"}
  FF_RECORDER_CHUNK_MB: {type: int, default: 4, doc: close a chunk at this size}
  FF_RECORDER_FLUSH_MS: {type: int, default: 500, doc: close a chunk at least this often; bounds what a crash loses}
  FF_RECORDER_SYNC_MS: {type: int, default: 2000, doc: "fsync (with the counters) at least this often in log time; bounds what a power loss loses"}
  FF_RECORDER_NO_COMPRESSION: {type: bool, default: false, doc: disable zstd}
  FF_RECORDER_PREROLL_S: {type: float, default: 2, doc: "sessions: how long messages wait for an episode's start"}
  FF_RECORDER_HOLD_S: {type: float, default: 0.25, doc: "sessions: how long a message waits before it goes into the recording episode (bounds a stop's delay)"}
  FF_RECORDER_SETTLE_S: {type: float, default: 1, doc: "sessions: how long after a stop the file waits for messages captured before it"}
crash_safety: >
  Completed chunks are flushed to the OS as they close; after SIGKILL the file reads back up to
  the last closed chunk (no summary); every FF_RECORDER_SYNC_MS the file is fsynced (a power
  loss loses at most that). An existing file is replaced (unlinked), never truncated under a
  reader. A write error (a full disk) ends the node with the error. A clean stop writes
  summary, chunk index and statistics, and fsyncs.
