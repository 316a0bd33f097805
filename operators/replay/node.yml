# Contract of the ff-replay node.
id: ff-replay
description: Re-emits the feelforce channels of an MCAP recording as dora outputs.
inputs: {}
outputs:
  "<topic>":
    type: the recorded Arrow payload, with the recorded metadata unchanged
    note: declare one output per recorded topic you want; undeclared topics are skipped with a warning
env:
  FF_REPLAY_PATH: {type: path, required: true, doc: the recording}
  FF_REPLAY_SPEED: {type: float, default: 1.0, doc: "1 = recorded timing (from log times), 2 = twice as fast, 0 = no pacing"}
  FF_REPLAY_TOPICS: {type: comma list, default: all, doc: topics to replay}
  FF_REPLAY_STRICT: {type: bool, default: false, doc: exit 1 after replaying a damaged file}
  FF_REPLAY_RESTAMP: {type: bool, default: false, doc: "stamp each message with the graph's clock when sent (recorded commands into a live sink, which refuses stale stamps)"}
  FF_REPLAY_PROGRESS_FILE: {type: path, doc: "progress for a supervising tool: `<replayed s> <total s>`, every 200 ms"}
end_of_file: the node returns, its outputs close, and downstream nodes see InputClosed.
damage: >
  Truncation and damaged chunks are logged with the byte offset; everything readable is
  replayed (reading resumes at the next intact chunk). A file that is not MCAP is an error.
