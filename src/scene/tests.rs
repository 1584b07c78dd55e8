use super::*;
use crate::calibration::Freedom;
use crate::kinematics::{world_from_camera, DEFAULT_HIP_HEIGHT_MM};

const CAMERA: &str = r#"
[camera]
width = 640
height = 480
fx = 608.0
fy = 609.6
cx = 320.0
cy = 240.0
"#;

const POSE_VIEW: &str = r#"
[[view]]
image = "frame.png"
[view.pose]
x_mm = -1500.0
y_mm = 0.0
z_mm = 480.0
yaw_deg = 180.0
pitch_deg = 20.0
roll_deg = 0.0
"#;

fn parse(text: &str) -> Result<Scene, SceneError> {
    Scene::parse(text, Path::new("dir/scene.toml"))
}

fn message(text: &str) -> String {
    parse(text)
        .expect_err("scene should be rejected")
        .to_string()
}

#[test]
fn pose_form_parses_into_the_given_nominal_pose() {
    let scene = parse(&format!(
        "{CAMERA}[field]\npreset = \"spl2020\"\n{POSE_VIEW}"
    ))
    .unwrap();
    assert_eq!(scene.intrinsics.fx, 608.0);
    assert_eq!(scene.intrinsics.distortion, [0.0; 5]);
    assert_eq!(scene.field, FieldDimensions::preset("spl2020").unwrap());
    assert_eq!(scene.fit, FitOptions::default());
    assert_eq!(scene.gate, GateOptions::default());
    let v = &scene.views[0];
    assert_eq!(v.image, "frame.png");
    assert_eq!(v.image_path, Path::new("dir/frame.png"));
    assert_eq!(v.line, 13);
    assert_eq!(v.source, PoseSource::Pose);
    assert_eq!((v.nominal.z_mm, v.nominal.pitch_deg), (480.0, 20.0));
}

#[test]
fn robot_and_joints_form_gives_the_kinematics_pose() {
    let text = format!(
        "{CAMERA}[field]\npreset = \"spl2019\"\n[fit]\ntranslation = \"free\"\n\
         [[view]]\nimage = \"a.png\"\n\
         [view.robot]\nx_mm = -2000.0\ny_mm = 300.0\ntheta_deg = 180.0\n\
         [view.joints]\nhead_yaw_deg = 10.0\nhead_pitch_deg = 15.0\n"
    );
    let scene = parse(&text).unwrap();
    assert_eq!(scene.fit.translation, Freedom::Free);
    let placement = Placement {
        x_mm: -2000.0,
        y_mm: 300.0,
        theta_deg: 180.0,
    };
    let body = BodyState::standing(10.0, 15.0);
    let expected = PoseRecord::of(&world_from_camera(&placement, &body, CameraName::Top));
    let v = &scene.views[0];
    assert_eq!(v.nominal, expected);
    match &v.source {
        PoseSource::Kinematics { body, legs, .. } => {
            assert_eq!(body.hip_height_mm, DEFAULT_HIP_HEIGHT_MM);
            assert!(legs.is_none());
        }
        other => panic!("expected kinematics, got {other:?}"),
    }
}

#[test]
fn leg_joints_set_the_hip_height_and_imu_angles_win_over_leg_tilt() {
    let text = format!(
        "{CAMERA}[field]\npreset = \"spl2020\"\n\
         [[view]]\nimage = \"a.png\"\n\
         [view.robot]\nx_mm = 0.0\ny_mm = 0.0\ntheta_deg = 0.0\ntorso_pitch_deg = 2.0\ncamera = \"bottom\"\n\
         [view.joints]\nhead_yaw_deg = 0.0\nhead_pitch_deg = 0.0\n\
         l_hip_pitch_deg = 0.0\nl_knee_pitch_deg = 0.0\nl_ankle_pitch_deg = 0.0\n\
         r_hip_pitch_deg = 0.0\nr_knee_pitch_deg = 0.0\nr_ankle_pitch_deg = 0.0\n"
    );
    let scene = parse(&text).unwrap();
    match &scene.views[0].source {
        PoseSource::Kinematics { body, camera, .. } => {
            assert!((body.hip_height_mm - 248.09).abs() < 1e-9);
            assert_eq!(body.torso_pitch_deg, 2.0);
            assert_eq!(*camera, CameraName::Bottom);
        }
        other => panic!("expected kinematics, got {other:?}"),
    }
    let partial = text.replace("r_ankle_pitch_deg = 0.0\n", "");
    let m = message(&partial);
    assert!(
        m.contains("view 1 [view.joints]: leg joints given without r_ankle_pitch_deg"),
        "{m}"
    );
}

#[test]
fn preset_with_overrides_and_explicit_dimensions_both_work() {
    let lab = format!(
        "{CAMERA}[field]\npreset = \"spl2020\"\nlength_mm = 6000\nwidth_mm = 4000.0\n{POSE_VIEW}"
    );
    let f = parse(&lab).unwrap().field;
    assert_eq!((f.length_mm, f.width_mm), (6000.0, 4000.0));
    assert_eq!(f.penalty_area_length_mm, 1650.0);

    let full = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/fields/spl2019.toml"
    ))
    .unwrap();
    let explicit = format!("{CAMERA}[field]\n{full}\n{POSE_VIEW}");
    assert_eq!(
        parse(&explicit).unwrap().field,
        FieldDimensions::preset("spl2019").unwrap()
    );

    let missing = format!("{CAMERA}[field]\nlength_mm = 9000.0\n{POSE_VIEW}");
    let m = message(&missing);
    assert!(m.contains("[field] has no "), "{m}");
}

#[test]
fn bad_values_name_file_line_key_and_expected_form() {
    let base = format!("{CAMERA}[field]\npreset = \"spl2020\"\n{POSE_VIEW}");
    let m = message(&base.replace("fx = 608.0", "fx = -608"));
    assert_eq!(
        m,
        "dir/scene.toml:5: [camera] fx = -608: expected a focal length > 0 px"
    );
    let m = message(&base.replace("z_mm = 480.0", "z_mm = nan"));
    assert!(
        m.starts_with("dir/scene.toml:17: view 1 [view.pose] z_mm = nan: expected"),
        "{m}"
    );
    let m = message(&base.replace("cy = 240.0", "cy = inf"));
    assert!(
        m.contains(":8: [camera] cy = inf: expected a principal point"),
        "{m}"
    );
    let m = message(&base.replace("fy = 609.6", "fy = 609.6\nfz = 1.0"));
    assert!(
        m.starts_with("dir/scene.toml:7: [camera] unknown key `fz`"),
        "{m}"
    );
    let m = message(&base.replace("spl2020", "spl2030"));
    assert!(
        m.contains("[field] preset = \"spl2030\": expected a preset name"),
        "{m}"
    );
    let m = message(&base.replace(
        "preset = \"spl2020\"",
        "preset = \"spl2020\"\nlenght_mm = 1",
    ));
    assert!(m.contains("[field] unknown key `lenght_mm`"), "{m}");
    let m = message(&base.replace("width = 640", "width = 640 = 3"));
    assert!(m.starts_with("dir/scene.toml:3:"), "{m}");
    assert!(!m.contains('\n'), "{m}");
    let m = message(
        &base
            .replace("translation", "x")
            .replace("[[view]]", "[fit]\ntranslation = \"loose\"\n[[view]]"),
    );
    assert!(m.contains("unknown variant `loose`"), "{m}");
}

#[test]
fn pose_form_must_be_one_or_the_other_and_look_at_the_ground() {
    let base = format!("{CAMERA}[field]\npreset = \"spl2020\"\n{POSE_VIEW}");
    let both = format!("{base}[view.joints]\nhead_yaw_deg = 0.0\nhead_pitch_deg = 0.0\n");
    assert!(message(&both).contains("view 1: it has both"));
    let sky = base.replace("pitch_deg = 20.0", "pitch_deg = -40.0");
    let m = message(&sky);
    assert!(
        m.contains("view 1 nominal pose: the camera sees no ground"),
        "{m}"
    );
    let none = format!("{CAMERA}[field]\npreset = \"spl2020\"\n");
    assert!(message(&none).contains("no [[view]]"));
}

#[test]
fn a_lab_field_too_short_for_the_preset_boxes_names_both_numbers() {
    let text = format!("{CAMERA}[field]\npreset = \"spl2020\"\nlength_mm = 3000\n{POSE_VIEW}");
    assert_eq!(
        message(&text),
        "dir/scene.toml: [field] penalty_area_length_mm = 1650 (from the preset): expected less \
         than half of length_mm = 3000 (the box must fit inside the field)"
    );
    let missing_table = format!("{CAMERA}{POSE_VIEW}");
    assert_eq!(
        message(&missing_table),
        "dir/scene.toml: missing key `field`"
    );
}

#[test]
fn a_fitted_heading_needs_a_fitted_placement() {
    let base = format!("{CAMERA}[field]\npreset = \"spl2020\"\n[fit]\nFIT\n{POSE_VIEW}");
    let both = parse(&base.replace("FIT", "placement = \"free\"\nheading = \"free\"")).unwrap();
    assert_eq!(
        (both.fit.placement, both.fit.heading),
        (Freedom::Free, Freedom::Free)
    );
    let shift_only = parse(&base.replace("FIT", "placement = \"free\"")).unwrap();
    assert_eq!(shift_only.fit.heading, Freedom::Fixed);
    let m = message(&base.replace("FIT", "heading = \"free\""));
    assert!(
        m.contains("[fit] heading = \"free\": expected \"fixed\", or placement = \"free\" too"),
        "{m}"
    );
}
