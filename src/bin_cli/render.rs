//! `nao-camcal render`'s arguments, turned into the library's [`RenderJob`].

use nao_camcal::calibration::Freedom;
use nao_camcal::sim::{EffectLevel, RenderJob, ScenarioParams, Site};
use std::path::PathBuf;

/// Arguments of `nao-camcal render`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// Directory to write into (scene.toml, frames, truth.toml; or scene-000/, ...).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the first scene; scene k gets seed + k.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Number of scenes.
    #[arg(long, default_value_t = 1)]
    pub count: usize,
    /// Field preset.
    #[arg(long, default_value = "spl2020", value_parser = ["spl2020", "spl2019"])]
    pub preset: String,
    /// Frame width in pixels (height is three quarters of it).
    #[arg(long, default_value_t = 640, value_parser = parse_width)]
    pub width: u32,
    /// Views per scene: 1, or 4 at head yaws spread over about ±35°.
    #[arg(long, default_value_t = 1, value_parser = parse_views)]
    pub views: usize,
    /// Whether the hidden offset has a translation: fixed (rotation only) or free.
    #[arg(long, default_value = "fixed", value_parser = parse_freedom)]
    pub translation: Freedom,
    /// Whether the robot stands off its nominal placement: fixed or free.
    #[arg(long, default_value = "fixed", value_parser = parse_freedom)]
    pub placement: Freedom,
    /// No effects and no occluders: exact geometry on a plain background.
    #[arg(long)]
    pub clean: bool,
    /// Strong effects (more blur, noise, vignetting, bent lines) instead of mild ones.
    #[arg(long, conflicts_with = "clean")]
    pub strong: bool,
    /// A hall at its worst: strong effects with sun stripes or shadows, at times a dark hall
    /// and motion blur.
    #[arg(long, conflicts_with_all = ["clean", "strong"])]
    pub harsh: bool,
    /// The harsh hall's light (sun stripes or shadows, at times a dark hall and motion blur)
    /// over the mild or strong effects, whose lines bend less than the harsh level's.
    #[arg(long, conflicts_with_all = ["clean", "harsh"])]
    pub harsh_light: bool,
    /// A lab hall as real NAO frames show it: a sharp lens, correlated flat noise, carpet
    /// grain, soft frayed lines that clip, 3-9 balls (unless --balls), clutter behind goals.
    #[arg(long, conflicts_with_all = ["clean", "strong", "harsh", "harsh_light"])]
    pub lab: bool,
    /// Give the lens distortion.
    #[arg(long)]
    pub distortion: bool,
    /// Robots standing in view.
    #[arg(long, default_value_t = 1)]
    pub robots: usize,
    /// Balls lying in view [default: 1; with --lab 3-9, drawn per scene].
    #[arg(long)]
    pub balls: Option<usize>,
    /// People (their legs) standing in view.
    #[arg(long, default_value_t = 0)]
    pub people: usize,
    /// Largest offset angle, each of yaw, pitch, roll (deg).
    #[arg(long, default_value_t = 5.0)]
    pub max_rotation_deg: f64,
    /// Largest placement error in x and y with `--placement free` (mm).
    #[arg(long, default_value_t = 100.0)]
    pub max_placement_error_mm: f64,
    /// Largest heading error with `--placement free` (deg): a robot set down by eye.
    #[arg(long, default_value_t = 0.0)]
    pub max_heading_error_deg: f64,
    /// Head pitch span of 4-view scenes (deg): the views alternate between two head pitches
    /// this far apart, which tells a heading error from a camera yaw.
    #[arg(long, default_value_t = 0.0)]
    pub head_pitch_span_deg: f64,
    /// How much higher the robot truly stands than the ready stance (mm; negative: lower, a
    /// crouching robot is about -90): the scene then gives no leg joints, so that the
    /// calibration fits the height.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub height_error_mm: f64,
    /// Where the robot stands: a random site (the default), or one of penalty-area,
    /// goal-area, centre-circle, halfway, touch-line, penalty-mark (on the penalty mark,
    /// facing the goal).
    #[arg(long, value_parser = parse_site)]
    pub site: Option<Site>,
    /// Write the whole accuracy suite into OUT/<name>/ instead (other scene options ignored).
    #[arg(long)]
    pub suite: bool,
}

fn parse_width(s: &str) -> Result<u32, String> {
    match s {
        "640" => Ok(640),
        "1280" => Ok(1280),
        _ => Err(format!("width {s}: expected 640 or 1280")),
    }
}

fn parse_views(s: &str) -> Result<usize, String> {
    match s {
        "1" => Ok(1),
        "4" => Ok(4),
        _ => Err(format!("views {s}: expected 1 or 4")),
    }
}

fn parse_site(s: &str) -> Result<Site, String> {
    Site::named(s).ok_or_else(|| {
        format!("site {s}: expected penalty-area, goal-area, centre-circle, halfway, touch-line or penalty-mark")
    })
}

fn parse_freedom(s: &str) -> Result<Freedom, String> {
    match s {
        "fixed" => Ok(Freedom::Fixed),
        "free" => Ok(Freedom::Free),
        _ => Err(format!("{s}: expected \"fixed\" or \"free\"")),
    }
}

impl RenderArgs {
    /// The job these arguments ask for.
    pub fn job(&self) -> RenderJob {
        RenderJob {
            out: self.out.clone(),
            seed: self.seed,
            count: self.count,
            params: self.params(),
            lab_balls: self.lab && self.balls.is_none(),
            suite: self.suite,
        }
    }

    /// The scenario params these arguments ask for.
    pub fn params(&self) -> ScenarioParams {
        ScenarioParams {
            preset: self.preset.clone(),
            width_px: self.width,
            views: self.views,
            translation: self.translation,
            placement: self.placement,
            max_rotation_deg: self.max_rotation_deg,
            max_placement_error_mm: self.max_placement_error_mm,
            max_heading_error_deg: self.max_heading_error_deg,
            head_pitch_span_deg: self.head_pitch_span_deg,
            effects: if self.clean {
                EffectLevel::Clean
            } else if self.lab {
                EffectLevel::Lab
            } else if self.harsh {
                EffectLevel::Harsh
            } else if self.strong {
                EffectLevel::Strong
            } else {
                EffectLevel::Mild
            },
            distortion: self.distortion,
            clutter: !self.clean,
            robots: if self.clean { 0 } else { self.robots },
            balls: if self.clean {
                0
            } else {
                self.balls.unwrap_or(1)
            },
            people: if self.clean { 0 } else { self.people },
            harsh_light: self.harsh_light,
            site: self.site,
            height_error_mm: self.height_error_mm,
            ..ScenarioParams::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use nao_camcal::sim::{lab_ball_count, read_truth, run_render};

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        render: RenderArgs,
    }

    /// Catches a broken numbering or seed series and arguments that clap would misread.
    #[test]
    fn two_scenes_go_to_numbered_directories_with_consecutive_seeds() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_str().unwrap();
        let cli = Cli::try_parse_from([
            "render",
            "--out",
            out,
            "--seed",
            "7",
            "--count",
            "2",
            "--preset",
            "spl2019",
            "--clean",
            "--translation",
            "free",
        ])
        .unwrap();
        let paths = run_render(&cli.render.job()).unwrap();
        assert_eq!(
            paths,
            vec![
                dir.path().join("scene-000/scene.toml"),
                dir.path().join("scene-001/scene.toml")
            ]
        );
        for (k, path) in paths.iter().enumerate() {
            let truth = read_truth(&path.with_file_name("truth.toml")).unwrap();
            assert_eq!(truth.seed, 7 + k as u64);
            assert_eq!(truth.params.preset, "spl2019");
            let text = std::fs::read_to_string(path).unwrap();
            assert!(
                text.contains("translation = \"free\"") && text.contains("image = \"frame.png\""),
                "{text}"
            );
        }
        assert!(Cli::try_parse_from(["render", "--out", out, "--width", "800"]).is_err());
        assert!(Cli::try_parse_from(["render", "--out", out, "--views", "2"]).is_err());
    }

    /// `--lab` asks for the lab level alone, and draws each scene's balls unless told.
    #[test]
    fn lab_scenes_draw_their_balls_unless_told() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_str().unwrap();
        for other in ["--clean", "--strong", "--harsh", "--harsh-light"] {
            assert!(Cli::try_parse_from(["render", "--out", out, "--lab", other]).is_err());
        }
        let told = Cli::try_parse_from(["render", "--out", out, "--lab", "--balls", "2"]).unwrap();
        assert_eq!(told.render.params().effects, EffectLevel::Lab);
        assert_eq!(told.render.params().balls, 2);
        let cli = Cli::try_parse_from(["render", "--out", out, "--lab", "--count", "2"]).unwrap();
        for path in run_render(&cli.render.job()).unwrap() {
            let truth = read_truth(&path.with_file_name("truth.toml")).unwrap();
            assert_eq!(truth.params.balls, lab_ball_count(truth.seed));
            assert!((3..=9).contains(&truth.params.balls));
        }
    }
}
