//! `ff-policy`: [`feelforce_policy_node::PolicyNode`] as a dora node (its ports:
//! `PolicyNode`'s `NodeDef`, or `feelforce nodes ff-policy`).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_policy_node::PolicyNode>()
}
