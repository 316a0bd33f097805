//! `ff-foxglove`: [`feelforce_foxglove_bridge::BridgeNode`] as a dora node: open Foxglove's
//! "Foxglove WebSocket" connection to the URL it logs (default `ws://127.0.0.1:8765`).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_foxglove_bridge::BridgeNode>()
}
