//! One row of a trial's physics trace.

/// The physics after one tick (what `FF_SIM_TRACE_FILE` holds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Simulated time, s.
    pub t_s: f64,
    /// The fingertip AnySkin's force (sensor units; NaN before its baseline).
    pub force_measured: f64,
    /// The finger force on the task's object, N.
    pub object_force_n: f64,
    /// Gripper opening, m.
    pub width_m: f64,
    /// TCP height above the table, m.
    pub tcp_z_m: f64,
    /// TCP rotation about the vertical since the start, rad.
    pub tcp_yaw_rad: f64,
}

impl TraceRow {
    /// The CSV header.
    pub const HEADER: &'static str =
        "t_s,force_measured,object_force_n,width_m,tcp_z_m,tcp_yaw_rad";

    /// One CSV line.
    pub fn csv(&self) -> String {
        format!(
            "{:.3},{:.4},{:.4},{:.5},{:.5},{:.5}",
            self.t_s,
            self.force_measured,
            self.object_force_n,
            self.width_m,
            self.tcp_z_m,
            self.tcp_yaw_rad
        )
    }

    /// Parses a line written by [`TraceRow::csv`].
    pub fn parse(line: &str) -> Option<Self> {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse().ok())
            .collect::<Option<_>>()?;
        let [
            t_s,
            force_measured,
            object_force_n,
            width_m,
            tcp_z_m,
            tcp_yaw_rad,
        ] = v[..]
        else {
            return None;
        };
        Some(TraceRow {
            t_s,
            force_measured,
            object_force_n,
            width_m,
            tcp_z_m,
            tcp_yaw_rad,
        })
    }
}
