//! `ff-dataset-writer`: [`feelforce_dataset_writer::WriterNode`] as a dora node. Inputs:
//! `state` (robot_state), `object_points` (points_3d), `force` (optional). Use `queue_policy:
//! backpressure` on every input: nothing may be lost. The dataset is written when the inputs
//! close (end of the replayed demonstration).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_dataset_writer::WriterNode>()
}
