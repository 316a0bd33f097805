# dora-hub node manifest of ff-replay, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-replay
namespace: feelforce
description: 'an MCAP recording''s feelforce channels back onto the graph''s edges, paced as recorded. Outputs of any other id may be declared too (any message). A source: it produces on its own'
categories:
- recorder
- sensor
keywords:
- replay
- feelforce
runtime: rust
entrypoint: target/release/ff-replay
build: cargo build --release --target-dir target --bin ff-replay
platforms:
- linux-x86_64
dora: ^1.1
env:
  FF_REPLAY_PATH:
    type: string
    description: Recording to replay; a path, relative to the dataflow's folder
  FF_REPLAY_PROGRESS_FILE:
    type: string
    description: 'Progress for a supervising tool (`feelforce preprocess`): the file holds `<replayed s> <total s>`, rewritten every 200 ms; a path, relative to the dataflow''s folder'
  FF_REPLAY_RESTAMP:
    type: bool
    default: false
    description: 'Stamp every message with the graph''s clock when it is sent, instead of its recorded stamp: recorded commands replayed into a live sink (which refuses commands older than FF_SINK_MAX_COMMAND_AGE_S by their stamp) or a live policy'
  FF_REPLAY_SPEED:
    type: float
    default: 1.0
    description: 'Timing: 1 = as recorded, 2 = twice as fast, 0 = no pacing (as fast as the graph takes)'
  FF_REPLAY_STRICT:
    type: bool
    default: false
    description: Exit with an error when the file is damaged (after replaying what is readable)
  FF_REPLAY_TOPICS:
    type: string
    description: 'Comma-separated topics to replay (default: all feelforce channels)'
