//! `survey.pose_noise`: off, the survey's bytes and its stage key are today's; on, the recorded poses carry the
//! error while the images stay where the robot truly stood.
#![allow(clippy::unwrap_used)]

use sstg_world::house::{HouseParams, generate};
use sstg_world::survey::{PoseNoise, SurveyParams, SurveySection, survey};

/// The files of a directory, by name, as SHA-256 digests.
fn files(dir: &std::path::Path) -> std::collections::BTreeMap<String, String> {
    sstg_core::fsx::read_tree(dir).unwrap().into_iter().map(|(k, v)| (k, sstg_core::ids::sha256_hex(&v))).collect()
}

#[test]
fn pose_noise_of_zero_gives_todays_bytes_and_key() {
    let house = generate("00800-sstg0", 3, &HouseParams::default());
    let dir = tempfile::tempdir().unwrap();
    let base = SurveyParams { scale: 0.1, ..Default::default() };
    // The same name in two places: a recording's file names follow its directory's.
    survey(&house, &dir.path().join("a/s"), &base).unwrap();
    let zero = PoseNoise { drift_per_m: 0.0, drift_per_rad: 0.0, loop_closure_m: 25.0 };
    let report = survey(&house, &dir.path().join("b/s"), &SurveyParams { pose_noise: zero, ..base }).unwrap();
    assert_eq!(report.drift_end_m, 0.0);
    assert_eq!(files(&dir.path().join("a/s")), files(&dir.path().join("b/s")));
    // The stage's parameters serialise as before, so its cache key is today's.
    let json = serde_json::to_string(&SurveySection::default()).unwrap();
    assert!(!json.contains("pose_noise"), "{json}");
}

#[test]
fn drift_moves_the_recorded_poses_and_not_the_images() {
    let house = generate("00800-sstg0", 3, &HouseParams::default());
    let dir = tempfile::tempdir().unwrap();
    let base = SurveyParams { scale: 0.1, ..Default::default() };
    survey(&house, &dir.path().join("exact"), &base).unwrap();
    let noise = PoseNoise { drift_per_m: 0.01, drift_per_rad: 0.005, loop_closure_m: 0.0 };
    let report = survey(&house, &dir.path().join("noisy"), &SurveyParams { pose_noise: noise, ..base }).unwrap();
    assert!(report.drift_end_m > 0.01, "{} m at the end", report.drift_end_m);
    let read = |d: &str| sstg_ros::read::read_recording(&dir.path().join(d)).unwrap();
    let (exact, noisy) = (read("exact"), read("noisy"));
    let topic = |b: &sstg_ros::read::Recording, t: &str| -> Vec<Vec<u8>> {
        b.messages.iter().filter(|m| m.topic == t).map(|m| m.data.clone()).collect()
    };
    for t in ["/camera/color/image_raw", "/camera/aligned_depth_to_color/image_raw"] {
        assert_eq!(topic(&exact, t), topic(&noisy, t), "{t} is rendered where the robot stood");
    }
    assert_ne!(topic(&exact, "/tf"), topic(&noisy, "/tf"), "the recorded poses carry the drift");
    assert!(PoseNoise { drift_per_m: f64::NAN, ..noise }.check().is_err());
    assert!(PoseNoise { drift_per_m: -0.1, ..noise }.check().unwrap_err().to_string().contains("drift_per_m"));
}
