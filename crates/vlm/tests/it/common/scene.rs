//! The PlaceSameColor scene of docs/demo-tasks.md: 640 x 480, cubes on the gray tray,
//! a red and a green bowl, and the detections of its first frame.

use std::time::Duration;

use t2reward_affordance::geometry::Rect;
use t2reward_affordance::{Detection, ImageSize};
use t2reward_vlm::plan::{PlanLimits, PlanOverrides};
use t2reward_vlm::planner::SetupRequest;
use t2reward_vlm::query::PromptImage;

#[allow(unused_imports)]
pub use t2reward_fake_vlm::scene::{SUBGOALS, TASK};

pub fn detection(label: &str, x1: f64, y1: f64, x2: f64, y2: f64) -> Detection {
    Detection::new(label, Rect::new(x1, y1, x2, y2).unwrap(), 0.9)
}

/// The first frame: three cubes on the tray (left), two bowls (right).
pub fn detections() -> Vec<Detection> {
    t2reward_fake_vlm::scene::DETECTIONS
        .iter()
        .map(|(label, [x1, y1, x2, y2])| {
            detection(
                label,
                (*x1).into(),
                (*y1).into(),
                (*x2).into(),
                (*y2).into(),
            )
        })
        .collect()
}

/// A 640 x 480 PNG (a plain picture: the fake VLM answers from the prompt).
pub fn image() -> PromptImage {
    let img = image::RgbImage::from_fn(640, 480, |x, y| {
        image::Rgb([(x % 256) as u8, (y % 256) as u8, 90])
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    PromptImage::from_encoded(out.into_inner()).unwrap()
}

pub fn request() -> SetupRequest {
    SetupRequest {
        task: TASK.to_owned(),
        image: Some(image()),
        image_size: ImageSize::new(640, 480),
        initial_detections: detections(),
        overrides: PlanOverrides::default(),
        limits: PlanLimits::default(),
        deadline: tokio::time::Instant::now() + Duration::from_secs(30),
    }
}
