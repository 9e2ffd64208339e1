//! Every check a request passes, once, at the edge: one step per request type turns
//! the wire message into checked domain values before any planning or frame work. A
//! failed check is INVALID_ARGUMENT naming the field's path and what was wrong.

use std::collections::HashMap;

use t2reward_affordance::{Detection, ImageSize, Rect};
use t2reward_filter::FilterConfig;
use t2reward_proto::v1 as pb;
use t2reward_vlm::plan::PlanOverrides;
use t2reward_vlm::query::PromptImage;

use crate::config::FilterDefaults;
use crate::core::error::{FieldError, FieldPath, ServiceError, filter_setting_error};
use crate::core::frame::{CheckedDetection, ObjectRef};
use crate::grpc::convert;
use crate::limits::RequestLimits;

/// INVALID_ARGUMENT when `count` entries at `path` exceed `max`.
pub fn count(path: FieldPath, count: usize, max: usize) -> Result<(), FieldError> {
    if count > max {
        return Err(FieldError::new(
            path,
            format!("has {count} entries, at most {max} allowed"),
        ));
    }
    Ok(())
}

/// INVALID_ARGUMENT when `text` at `path` is longer than `max` bytes.
pub fn bytes(path: FieldPath, text: &str, max: usize) -> Result<(), FieldError> {
    if text.len() > max {
        return Err(FieldError::new(
            path,
            format!("is {} bytes long, at most {max} allowed", text.len()),
        ));
    }
    Ok(())
}

/// How far outside the image a box may reach, as a multiple of the image size: objects
/// at the border are partly outside, but a box a whole image away is a bug upstream.
const OUTSIDE_MARGIN: f64 = 1.0;

/// A detection's box, checked: finite, ordered (x1 < x2, y1 < y2) and not far outside
/// the image. The error's path is relative to the box.
pub fn rect(b: Option<&pb::BoundingBox>, image: ImageSize) -> Result<Rect, FieldError> {
    let here = FieldPath::here;
    let Some(b) = b else {
        return Err(FieldError::new(here(), "missing"));
    };
    let (x1, y1, x2, y2) = (
        f64::from(b.x1),
        f64::from(b.y1),
        f64::from(b.x2),
        f64::from(b.y2),
    );
    for (name, value) in [("x1", x1), ("y1", y1), ("x2", x2), ("y2", y2)] {
        if !value.is_finite() {
            return Err(FieldError::new(
                here().field(name),
                format!("must be finite, got {value}"),
            ));
        }
    }
    if x1 >= x2 || y1 >= y2 {
        return Err(FieldError::new(
            here(),
            format!("corners must satisfy x1 < x2 and y1 < y2, got ({x1}, {y1}, {x2}, {y2})"),
        ));
    }
    let (w, h) = (f64::from(image.width), f64::from(image.height));
    let (mx, my) = (OUTSIDE_MARGIN * w, OUTSIDE_MARGIN * h);
    // Every corner, not only the box as a whole: a box from -1e30 to the image's middle
    // overlaps the image but says nothing about where the object is.
    let within = |v: f64, size: f64, margin: f64| (-margin..=size + margin).contains(&v);
    if !(within(x1, w, mx) && within(x2, w, mx) && within(y1, h, my) && within(y2, h, my)) {
        return Err(FieldError::new(
            here(),
            format!(
                "({x1}, {y1}, {x2}, {y2}) reaches far outside the {}x{} image",
                image.width, image.height
            ),
        ));
    }
    Rect::new(x1, y1, x2, y2).map_err(|e| FieldError::new(here(), e.to_string()))
}

/// How detections may name their object: by label only (OpenEpisode's initial
/// detections, which come before any plan), or also by index among an open episode's
/// `objects`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Naming {
    LabelsOnly,
    LabelsOrIndex { objects: usize },
}

/// A detection checked field by field: its object named by a non-empty label of
/// bounded length or (where `naming` allows) an index within the objects, not both; a
/// score in [0, 1] (0, "none given", counts as 1) and a box as [`rect`] wants it. The
/// error's path is relative to the detection.
pub fn detection<'a>(
    d: &'a pb::Detection,
    image: ImageSize,
    max_label_bytes: usize,
    naming: Naming,
) -> Result<CheckedDetection<'a>, FieldError> {
    let object = object(d, max_label_bytes, naming)?;
    if !(d.score.is_finite() && (0.0..=1.0).contains(&d.score)) {
        return Err(FieldError::new(
            FieldPath::here().field("score"),
            format!("must be in [0, 1], got {}", d.score),
        ));
    }
    let rect =
        rect(d.r#box.as_ref(), image).map_err(|e| e.within(FieldPath::here().field("box")))?;
    let score = if d.score == 0.0 { 1.0 } else { d.score };
    Ok(CheckedDetection {
        object,
        rect,
        score,
    })
}

/// The object a detection names, by `label` or `label_index`.
fn object(
    d: &pb::Detection,
    max_label_bytes: usize,
    naming: Naming,
) -> Result<ObjectRef<'_>, FieldError> {
    let label = || FieldPath::here().field("label");
    let index = || FieldPath::here().field("label_index");
    match (d.label_index, naming) {
        (None, _) => {
            if d.label.trim().is_empty() {
                return Err(FieldError::new(
                    label(),
                    "must not be empty (name the object, or give label_index)",
                ));
            }
            bytes(label(), &d.label, max_label_bytes)?;
            Ok(ObjectRef::Label(&d.label))
        }
        (Some(_), Naming::LabelsOnly) => Err(FieldError::new(
            index(),
            "is accepted only in the frames of an open episode; name the object by label here",
        )),
        (Some(_), Naming::LabelsOrIndex { .. }) if !d.label.is_empty() => Err(FieldError::new(
            index(),
            "is set together with label; give one of them",
        )),
        (Some(i), Naming::LabelsOrIndex { objects }) => {
            if (i as usize) < objects {
                Ok(ObjectRef::Index(i))
            } else {
                Err(FieldError::new(
                    index(),
                    format!(
                        "is {i}, but the episode's plan has {objects} objects (indices 0..{objects})"
                    ),
                ))
            }
        }
    }
}

/// Every detection of the list at `path`, checked in order; the first bad one fails.
pub fn detections<'a>(
    list: &'a [pb::Detection],
    path: &FieldPath,
    image: ImageSize,
    max_label_bytes: usize,
    naming: Naming,
) -> Result<Vec<CheckedDetection<'a>>, FieldError> {
    list.iter()
        .enumerate()
        .map(|(i, d)| {
            detection(d, image, max_label_bytes, naming)
                .map_err(|e| e.within(path.clone().index(i)))
        })
        .collect()
}

/// A frame's detections for an episode of `objects` objects on an `image`-sized
/// picture: at most `max_detections_per_frame` of them, each checked. The error names
/// the frame.
pub fn frame_detections<'a>(
    frame: &'a pb::Frame,
    image: ImageSize,
    objects: usize,
    limits: &RequestLimits,
) -> Result<Vec<CheckedDetection<'a>>, ServiceError> {
    let path = FieldPath::new("detections");
    let max = limits.max_detections_per_frame;
    if frame.detections.len() > max {
        return Err(ServiceError::invalid_frame(
            frame.index,
            FieldError::new(
                path,
                format!(
                    "has {} detections, at most {max} allowed",
                    frame.detections.len()
                ),
            ),
        ));
    }
    detections(
        &frame.detections,
        &path,
        image,
        limits.max_label_bytes,
        Naming::LabelsOrIndex { objects },
    )
    .map_err(|e| ServiceError::invalid_frame(frame.index, e))
}

/// An encoded image (OpenEpisode's first frame, Recheck's current one), decoded far
/// enough to know its size and held to the byte and pixel limits.
pub fn image(
    bytes: Vec<u8>,
    limits: &RequestLimits,
) -> Result<(PromptImage, ImageSize), FieldError> {
    let path = || FieldPath::new("image");
    if bytes.len() > limits.max_image_bytes {
        return Err(FieldError::new(
            path(),
            format!(
                "is {} bytes, at most {} allowed",
                bytes.len(),
                limits.max_image_bytes
            ),
        ));
    }
    let image =
        PromptImage::from_encoded(bytes).map_err(|e| FieldError::new(path(), e.reason()))?;
    let (width, height) = image.dimensions();
    let size = ImageSize::new(width, height);
    pixels(path(), size, limits)?;
    if !size.is_valid() {
        return Err(FieldError::new(
            path(),
            format!("has no pixels ({width}x{height})"),
        ));
    }
    Ok((image, size))
}

/// An image of `size` (sent, or only declared in `image_size`) within the pixel limit.
fn pixels(path: FieldPath, size: ImageSize, limits: &RequestLimits) -> Result<(), FieldError> {
    let (width, height) = (size.width, size.height);
    let pixels = u64::from(width) * u64::from(height);
    if pixels > limits.max_image_pixels {
        return Err(FieldError::new(
            path,
            format!(
                "is {width}x{height} = {pixels} pixels, at most {} allowed",
                limits.max_image_pixels
            ),
        ));
    }
    Ok(())
}

/// An OpenEpisodeRequest that passed every check that does not need the plan.
#[derive(Debug)]
pub struct OpenEpisode {
    pub task: String,
    pub labels: HashMap<String, String>,
    /// The first frame, absent when every setup stage is overridden.
    pub image: Option<PromptImage>,
    pub image_size: ImageSize,
    pub filter: FilterConfig,
    pub trace_length: u32,
    pub initial_detections: Vec<Detection>,
    pub overrides: PlanOverrides,
}

/// Checks an OpenEpisodeRequest: the task, labels, plan overrides, image, the filter
/// settings that do not depend on the number of subgoals, and the initial detections.
pub fn open_episode(
    request: pb::OpenEpisodeRequest,
    limits: &RequestLimits,
    filter_defaults: &FilterDefaults,
) -> Result<OpenEpisode, ServiceError> {
    let task = request.task.trim().to_owned();
    if task.is_empty() {
        return Err(ServiceError::invalid(
            "task",
            "must not be empty: say what the robot should do",
        ));
    }
    bytes(FieldPath::new("task"), &task, limits.max_task_bytes)?;
    request_labels(&request.labels, limits)?;
    overrides(request.plan.as_ref(), limits)?;
    let (image, image_size) = if request.image.is_empty() {
        let size = request
            .image_size
            .as_ref()
            .map(|s| ImageSize::new(s.width, s.height));
        match size {
            Some(size) if size.is_valid() => {
                pixels(FieldPath::new("image_size"), size, limits)?;
                (None, size)
            }
            _ => {
                return Err(ServiceError::invalid(
                    "image",
                    "send the first frame (PNG or JPEG), or image_size when every setup stage is overridden",
                ));
            }
        }
    } else {
        let (image, size) = image(request.image, limits)?;
        (Some(image), size)
    };
    let (filter, trace_length) = convert::filter_config(request.filter.as_ref(), filter_defaults)?;
    subgoal_free_settings(&filter)?;
    let list = FieldPath::new("initial_detections");
    count(
        list.clone(),
        request.initial_detections.len(),
        limits.max_detections_per_frame,
    )?;
    let initial_detections = detections(
        &request.initial_detections,
        &list,
        image_size,
        limits.max_label_bytes,
        Naming::LabelsOnly,
    )?
    .iter()
    .filter_map(|d| d.to_owned_detection(&[]))
    .collect();
    Ok(OpenEpisode {
        task,
        labels: request.labels,
        image,
        image_size,
        filter,
        trace_length,
        initial_detections,
        overrides: convert::plan_overrides(request.plan.as_ref()),
    })
}

/// The filter settings whose range does not depend on the plan, checked before any
/// VLM work: the filter's own validation for as many subgoals as the weights given (or
/// one), so only the weights' count is left for when the plan is known.
fn subgoal_free_settings(filter: &FilterConfig) -> Result<(), ServiceError> {
    let subgoals = filter.subgoal_weights.as_ref().map_or(1, Vec::len).max(1);
    filter
        .validate(subgoals)
        .map_err(|e| filter_setting_error(&e))
}

fn request_labels(
    labels: &HashMap<String, String>,
    limits: &RequestLimits,
) -> Result<(), FieldError> {
    count(
        FieldPath::new("labels"),
        labels.len(),
        limits.max_request_labels,
    )?;
    for (key, value) in labels {
        let path = || FieldPath::new("labels").key(key);
        bytes(path(), key, limits.max_request_label_bytes)?;
        bytes(path(), value, limits.max_request_label_bytes)?;
    }
    Ok(())
}

/// The list at `path`: at most `max_count` entries, each at most `max_bytes` long.
fn strings(
    path: FieldPath,
    items: &[String],
    max_count: usize,
    max_bytes: usize,
) -> Result<(), FieldError> {
    count(path.clone(), items.len(), max_count)?;
    for (i, item) in items.iter().enumerate() {
        bytes(path.clone().index(i), item, max_bytes)?;
    }
    Ok(())
}

/// Bounds on what the client supplies, before any stage runs on it.
fn overrides(
    overrides: Option<&pb::PlanOverrides>,
    limits: &RequestLimits,
) -> Result<(), FieldError> {
    let Some(o) = overrides else {
        return Ok(());
    };
    let plan = || FieldPath::new("plan");
    let (labels, programs) = (limits.max_label_bytes, limits.max_affordance_bytes);
    strings(
        plan().field("objects"),
        &o.objects,
        limits.max_objects,
        labels,
    )?;
    count(
        plan().field("subgoals"),
        o.subgoals.len(),
        limits.max_subgoals,
    )?;
    for (i, subgoal) in o.subgoals.iter().enumerate() {
        let at = || plan().field("subgoals").index(i);
        // A subgoal's text is a sentence, like a task.
        bytes(at().field("text"), &subgoal.text, limits.max_task_bytes)?;
        bytes(at().field("target"), &subgoal.target, labels)?;
        let references = &subgoal.references;
        strings(
            at().field("references"),
            references,
            limits.max_objects,
            labels,
        )?;
    }
    count(
        plan().field("initial_status"),
        o.initial_status.len(),
        limits.max_subgoals,
    )?;
    let affordances = &o.affordances;
    strings(
        plan().field("affordances"),
        affordances,
        limits.max_subgoals,
        programs,
    )?;
    Ok(())
}

/// A RecheckRequest's image, checked as OpenEpisode's is.
/// Recheck's boxes, before any is looked at: as many as a frame may carry, and no more
/// distinct labels than a plan may have objects (each unknown label may become one).
pub fn recheck_detections(
    detections: &[pb::Detection],
    limits: &RequestLimits,
) -> Result<(), FieldError> {
    let path = || FieldPath::new("detections");
    count(path(), detections.len(), limits.max_detections_per_frame)?;
    let labels: std::collections::HashSet<&str> =
        detections.iter().map(|d| d.label.trim()).collect();
    if labels.len() > limits.max_objects {
        return Err(FieldError::new(
            path(),
            format!(
                "name {} distinct labels, more than the {} objects a plan may have",
                labels.len(),
                limits.max_objects
            ),
        ));
    }
    Ok(())
}

pub fn recheck_image(
    image_bytes: Vec<u8>,
    limits: &RequestLimits,
) -> Result<PromptImage, ServiceError> {
    Ok(image(image_bytes, limits)?.0)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    fn bbox(x1: f32, y1: f32, x2: f32, y2: f32) -> Option<pb::BoundingBox> {
        Some(pb::BoundingBox { x1, y1, x2, y2 })
    }

    #[test]
    fn detection_errors_name_the_sub_field() {
        let image = ImageSize::new(640, 480);
        let bad = |d: pb::Detection| {
            detection(&d, image, 8, Naming::LabelsOnly)
                .map(|_| ())
                .unwrap_err()
        };
        let d = |label: &str, score: f32, b| pb::Detection {
            label: label.into(),
            r#box: b,
            score,
            label_index: None,
        };
        assert_eq!(
            bad(d(" ", 1.0, bbox(0.0, 0.0, 1.0, 1.0))).path.as_str(),
            "label"
        );
        assert_eq!(
            bad(d("much too long", 1.0, bbox(0.0, 0.0, 1.0, 1.0))).message,
            "is 13 bytes long, at most 8 allowed"
        );
        assert_eq!(
            bad(d("cube", 1.5, bbox(0.0, 0.0, 1.0, 1.0))).path.as_str(),
            "score"
        );
        assert_eq!(bad(d("cube", 1.0, None)).path.as_str(), "box");
        let nan = bad(d("cube", 1.0, bbox(0.0, f32::NAN, 1.0, 1.0)));
        assert_eq!(nan.path.as_str(), "box.y1");
        assert_eq!(nan.message, "must be finite, got NaN");
        let unscored = d("cube", 0.0, bbox(1.0, 2.0, 3.0, 4.0));
        let checked = detection(&unscored, image, 8, Naming::LabelsOnly).unwrap();
        assert_eq!(checked.object, ObjectRef::Label("cube"));
        assert!((checked.score - 1.0).abs() < f32::EPSILON, "0 counts as 1");
    }

    #[test]
    fn objects_by_index_are_checked_against_the_episodes_objects() {
        let image = ImageSize::new(640, 480);
        let two = Naming::LabelsOrIndex { objects: 2 };
        let by_index = |label: &str, index| pb::Detection {
            label: label.into(),
            r#box: bbox(1.0, 2.0, 3.0, 4.0),
            score: 1.0,
            label_index: Some(index),
        };
        let second = by_index("", 1);
        let checked = detection(&second, image, 8, two).unwrap();
        assert_eq!(checked.object, ObjectRef::Index(1));
        let beyond = detection(&by_index("", 2), image, 8, two).unwrap_err();
        assert_eq!(beyond.path.as_str(), "label_index");
        assert_eq!(
            beyond.message,
            "is 2, but the episode's plan has 2 objects (indices 0..2)"
        );
        let both = detection(&by_index("cube", 0), image, 8, two).unwrap_err();
        assert_eq!(both.message, "is set together with label; give one of them");
        let before_plan = detection(&by_index("", 0), image, 8, Naming::LabelsOnly).unwrap_err();
        assert_eq!(before_plan.path.as_str(), "label_index");
        let neither = pb::Detection {
            label_index: None,
            ..by_index("", 0)
        };
        assert_eq!(
            detection(&neither, image, 8, two)
                .unwrap_err()
                .path
                .as_str(),
            "label"
        );
    }

    #[test]
    fn settings_out_of_range_are_refused_before_any_plan() {
        let alpha = FilterConfig {
            alpha: 1.5,
            ..FilterConfig::default()
        };
        let err = subgoal_free_settings(&alpha).unwrap_err();
        assert_eq!(
            err.to_string(),
            "filter.alpha: expected a number in [0, 1], got 1.5"
        );
        let weights = FilterConfig {
            subgoal_weights: Some(vec![0.5, 0.5, 0.5]),
            ..FilterConfig::default()
        };
        assert!(
            subgoal_free_settings(&weights).is_ok(),
            "the count of weights waits for the plan"
        );
        let negative = FilterConfig {
            subgoal_weights: Some(vec![0.5, -1.0]),
            ..FilterConfig::default()
        };
        assert!(
            subgoal_free_settings(&negative)
                .unwrap_err()
                .to_string()
                .starts_with("filter.subgoal_weights"),
        );
    }
}
