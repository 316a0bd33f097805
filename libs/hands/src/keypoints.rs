//! Hands -> the `keypoints_2d` schema.

use feelforce_geometry::retarget::{FTF9_FROM_MEDIAPIPE, HandLayout};
use feelforce_schemas::{Header, Keypoint2d, Keypoints2d};

use crate::pipeline::Hand;

/// The keypoints of one camera frame in `layout`: the hand's landmarks (confidence = hand
/// presence), or, without a hand, the same number of points marked not visible (NaN, confidence
/// 0) so every message of a stream has the same rows.
pub fn hand_keypoints(
    hand: Option<&Hand>,
    header: Header,
    layout: HandLayout,
    width: u32,
    height: u32,
) -> Keypoints2d {
    let ids: Vec<usize> = match layout {
        HandLayout::Mediapipe21 => (0..21).collect(),
        HandLayout::Ftf9 => FTF9_FROM_MEDIAPIPE.to_vec(),
    };
    let points = ids
        .iter()
        .map(|&i| match hand {
            Some(h) => Keypoint2d {
                u_px: h.landmarks_px[i][0] as f64,
                v_px: h.landmarks_px[i][1] as f64,
                confidence: h.presence.clamp(0.0, 1.0),
                visible: true,
                interpolated: false,
            },
            None => Keypoint2d::MISSING,
        })
        .collect();
    Keypoints2d {
        header,
        point_set: layout.name().into(),
        width,
        height,
        points,
    }
}
