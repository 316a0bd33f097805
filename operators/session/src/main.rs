//! `ff-session`: [`feelforce_session::node::SessionNode`] as a dora node. Wire its `control`
//! to the recorder's `control`, `rezero` to the glove's, `stop` to the sources' `stop`, and the
//! recorder's `report` and the glove's `force`/`raw` back (see dataflows/collect-human.yml).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_session::node::SessionNode>()
}
