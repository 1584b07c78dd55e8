use nao_camcal::field::*;
use nao_camcal::geometry::*;
use nao_camcal::sim::*;
fn main() {
    let m = FieldModel::new(FieldDimensions::preset("spl2020").unwrap());
    let pose = PoseRecord {
        x_mm: -2600.0,
        y_mm: 600.0,
        z_mm: 480.0,
        yaw_deg: 160.0,
        pitch_deg: 18.0,
        roll_deg: 0.0,
    };
    let v = CameraView::new(Intrinsics::nao_v6_upper(640, 480), pose.to_isometry());
    let t = std::time::Instant::now();
    let img = render_field(&m, &v, &Materials::default());
    eprintln!("{:?}", t.elapsed());
    img.save("/tmp/r.png").unwrap();
    let b = nao_camcal::pipeline::warp::warp_to_birds_eye(
        &img,
        &v,
        &nao_camcal::pipeline::warp::BirdsEyeParams {
            ground_limit: Some([-5200.0, 5200.0, -3700.0, 3700.0]),
            ..Default::default()
        },
    )
    .unwrap();
    b.image.save("/tmp/b.png").unwrap();
}
#[allow(dead_code)]
fn birds() {}
