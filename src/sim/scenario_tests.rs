//! Scenarios against their definitions: poses from the kinematics and the offset, files that
//! reproduce the truth, views that a calibration can use.

use super::*;
use crate::calibration::Freedom;
use crate::field::{FieldDimensions, FieldModel};
use crate::geometry::{rotation_angle_between, CameraView, PoseRecord};

fn small(views: usize) -> ScenarioParams {
    ScenarioParams {
        views,
        translation: Freedom::Free,
        placement: Freedom::Free,
        distortion: true,
        robots: 2,
        balls: 1,
        ..ScenarioParams::default()
    }
}

/// Catches a wrong composition order of offset and placement error, and a scene file that
/// loses precision or swaps fields: nominal pose from scene.toml (through the kinematics of
/// its robot and joints, as `calibrate` reads it) plus the offset and the placement error
/// from truth.toml must give the true pose.
#[test]
fn written_nominal_pose_and_offset_reproduce_the_true_pose() {
    let scenario = render_scenario(11, &small(4)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let scene_path = write_scenario(dir.path(), &scenario).unwrap();
    let scene: SceneFile = toml::from_str(&std::fs::read_to_string(&scene_path).unwrap()).unwrap();
    let truth = read_truth(&dir.path().join("truth.toml")).unwrap();
    assert_eq!(scene.view.len(), 4);
    assert_eq!(scene.field.preset, "spl2020");
    assert_eq!(
        (scene.fit.translation, scene.fit.placement),
        (Freedom::Free, Freedom::Free)
    );
    assert_eq!(scene.camera, scenario.intrinsics);
    let [dx, dy] = truth.placement_mm;
    assert!(dx.abs() <= 100.0 && dy.abs() <= 100.0 && (dx, dy) != (0.0, 0.0));
    let read = crate::scene::Scene::from_file(&scene_path).unwrap();
    for (i, (view, t)) in scene.view.iter().zip(&truth.view).enumerate() {
        assert_eq!(view.image, format!("frame-{i}.png"));
        assert!(dir.path().join(&view.image).exists());
        assert!(view.pose.is_none() && view.robot.is_some() && view.joints.is_some());
        // The renderer's robots stand ready, and the scene says so with their legs.
        let ready = crate::kinematics::LegJoints::READY;
        assert!(matches!(
            read.views[i].source,
            crate::scene::PoseSource::Kinematics { legs: Some((l, r)), .. } if l == ready && r == ready
        ));
        let nominal = read.views[i].nominal.to_isometry();
        let shift: crate::geometry::Isometry<crate::geometry::World, crate::geometry::World> =
            crate::geometry::Isometry::translation(dx, dy, 0.0);
        let rebuilt = shift * truth.offset.apply(&nominal);
        let expected = t.true_pose.to_isometry();
        let angle = rotation_angle_between(&rebuilt.inner.rotation, &expected.inner.rotation);
        let distance =
            (rebuilt.inner.translation.vector - expected.inner.translation.vector).norm();
        assert!(
            angle < 1e-9 && distance < 1e-6,
            "view {i}: {angle} rad, {distance} mm"
        );
        // The frame on disk is the rendered one.
        let png = image::open(dir.path().join(&view.image))
            .unwrap()
            .to_luma8();
        assert_eq!(png.as_raw(), scenario.views[i].frame.as_raw());
    }
}

/// Catches a scene file that `calibrate` reads into another input than the renderer's own,
/// and so answers otherwise than the in-memory suite and the daemon's path: the robot, its
/// joints and the frames come back bit for bit, and so does the answer (a last bit of the
/// nominal rotation, lost when the pose is read back through its Euler angles, can turn an
/// answer into a refusal).
#[test]
fn a_scene_read_from_its_file_calibrates_exactly_as_in_memory() {
    let params = ScenarioParams {
        placement: Freedom::Free,
        ..ScenarioParams::default()
    };
    let scenario = render_scenario(53001, &params).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let scene_path = write_scenario(dir.path(), &scenario).unwrap();
    let from_file = crate::scene::Scene::from_file(&scene_path)
        .unwrap()
        .load_input()
        .unwrap();
    let in_memory = scenario.calibration_input().unwrap();
    for (f, m) in from_file.views.iter().zip(&in_memory.views) {
        assert_eq!(f.frame.as_raw(), m.frame.as_raw());
        assert_eq!(f.nominal.inner, m.nominal.inner);
        assert_eq!(f.torso, m.torso);
    }
    let answer = |input| {
        crate::calibration::calibrate(input, &mut crate::debug::NoDebug)
            .map(|c| (c.offset, c.placement_mm))
            .map_err(|e| e.to_string())
    };
    let (a, b) = (answer(&from_file), answer(&in_memory));
    assert!(a.is_ok(), "{a:?}");
    assert_eq!(a, b);
}

/// Catches placements that do not follow the kinematics, the pitch range or the field.
#[test]
fn views_come_from_the_kinematics_of_a_robot_on_the_field() {
    let scenario = render_scenario(5, &small(4)).unwrap();
    let d = FieldDimensions::preset("spl2020").unwrap();
    let yaws: Vec<f64> = scenario.views.iter().map(|v| v.head_yaw_deg).collect();
    assert!(
        (yaws[3] - yaws[0] - 70.0).abs() < 1e-9,
        "head yaws {yaws:?}"
    );
    for view in &scenario.views {
        let body = crate::kinematics::BodyState::standing(view.head_yaw_deg, view.head_pitch_deg);
        let nominal = crate::kinematics::world_from_camera(
            &scenario.placement,
            &body,
            crate::kinematics::CameraName::Top,
        );
        assert_eq!(PoseRecord::of(&nominal), PoseRecord::of(&view.nominal_pose));
        let pitch = PoseRecord::of(&view.nominal_pose).pitch_deg;
        assert!((15.0..=25.0).contains(&pitch), "camera pitch {pitch}");
        let back = nominal_from_truth(
            &view.true_pose,
            &scenario.offset,
            scenario.placement_error_mm,
        );
        assert!((back.inner.translation.vector - nominal.inner.translation.vector).norm() < 1e-6);
    }
    let truly_x = scenario.placement.x_mm + scenario.placement_error_mm[0];
    let truly_y = scenario.placement.y_mm + scenario.placement_error_mm[1];
    assert!(truly_x.abs() < d.length_mm / 2.0 && truly_y.abs() < d.width_mm / 2.0);
}

/// Catches hidden non-determinism in placement, dressing or rendering.
#[test]
fn a_scenario_is_a_function_of_its_seed() {
    let params = ScenarioParams {
        robots: 1,
        ..ScenarioParams::default()
    };
    let a = render_scenario(3, &params).unwrap();
    let b = render_scenario(3, &params).unwrap();
    assert_eq!(a.offset, b.offset);
    assert_eq!(a.props, b.props);
    assert_eq!(a.views[0].frame.as_raw(), b.views[0].frame.as_raw());
    let c = render_scenario(4, &params).unwrap();
    assert_ne!(a.offset, c.offset);
}

/// Every accuracy-suite scene must be calibratable: two line directions with enough length
/// in every view from the true camera (occluders included), offsets and errors in range.
/// Checked from the stance and props only (no frames), so the whole suite stays fast.
#[test]
fn every_suite_scene_sees_two_line_directions() {
    let suite = accuracy_suite();
    assert!(suite.len() >= 64, "{} scenes", suite.len());
    for (name, seed, params) in &suite {
        let plan = plan_scenario(*seed, params).unwrap();
        let model = FieldModel::new(FieldDimensions::preset(&params.preset).unwrap());
        for (i, pose) in plan.true_poses.iter().enumerate() {
            let view = CameraView::new(plan.intrinsics, *pose);
            let seen = visible_lines(&model, &view, &plan.props);
            assert!(
                is_calibratable(&seen, plan.intrinsics.width, plan.site.min_line_length()),
                "{name} (seed {seed}) view {i} sees {seen:?}"
            );
        }
        let o = plan.offset;
        let r = params.max_rotation_deg;
        assert!(o.yaw_deg.abs() <= r && o.pitch_deg.abs() <= r && o.roll_deg.abs() <= r);
        if params.translation == Freedom::Fixed {
            assert_eq!(o.translation_mm, [0.0; 3], "{name}");
        }
    }
}

/// Issue 6 asks for ≥ 40 cluttered scenes from ≥ 10 placements around the whole field: each
/// of the harsh and hall kinds has 40 scenes, stands at ≥ 10 places metres apart, and in
/// every quarter of the field.
#[test]
fn the_cluttered_kinds_stand_all_around_the_field() {
    for kind in ["harsh-", "hall-"] {
        let scenes: Vec<_> = accuracy_suite()
            .into_iter()
            .filter(|(name, _, _)| name.starts_with(kind))
            .collect();
        assert!(scenes.len() >= 40, "{kind}: {} scenes", scenes.len());
        let spots: Vec<_> = scenes
            .iter()
            .map(|(_, seed, params)| plan_scenario(*seed, params).unwrap().placement)
            .collect();
        let mut apart: Vec<&crate::kinematics::Placement> = Vec::new();
        for p in &spots {
            if apart
                .iter()
                .all(|q| (p.x_mm - q.x_mm).hypot(p.y_mm - q.y_mm) > 1000.0)
            {
                apart.push(p);
            }
        }
        assert!(
            apart.len() >= 10,
            "{kind}: {} places a metre apart",
            apart.len()
        );
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let n = spots
                .iter()
                .filter(|p| p.x_mm * sx > 0.0 && p.y_mm * sy > 0.0)
                .count();
            assert!(n >= 3, "{kind}: {n} scenes in the quarter ({sx}, {sy})");
        }
    }
}
