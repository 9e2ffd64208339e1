//! One question to a VLM: stage, optional system text, user text, optional image.

use std::sync::Arc;

use base64::Engine as _;

use crate::fingerprint::fingerprint;
use crate::stage::Stage;

/// An encoded RGB image (PNG or JPEG) sent with a query, with its SHA-256 for cassette
/// fingerprints. Cheap to clone.
#[derive(Clone)]
pub struct PromptImage {
    bytes: Arc<[u8]>,
    mime: &'static str,
    sha256: Arc<str>,
    width: u32,
    height: u32,
    /// The hash of the decoded pixels, computed on first use (cassette keys only).
    pixels_sha256: Arc<std::sync::OnceLock<Arc<str>>>,
}

/// The image bytes are neither PNG nor JPEG, or cannot be decoded.
#[derive(Debug, thiserror::Error)]
#[error("image: {0}")]
pub struct ImageFormatError(String);

impl ImageFormatError {
    pub(crate) fn new(message: impl Into<String>) -> Self {
        Self(message.into())
    }

    /// What is wrong with the image, without the `image:` prefix (for callers that
    /// name the field themselves).
    pub fn reason(&self) -> &str {
        &self.0
    }
}

impl PromptImage {
    /// Takes PNG or JPEG bytes; reads the header for the format and size.
    pub fn from_encoded(bytes: impl Into<Arc<[u8]>>) -> Result<Self, ImageFormatError> {
        let bytes: Arc<[u8]> = bytes.into();
        let format = image::guess_format(&bytes)
            .map_err(|err| ImageFormatError(format!("unknown format ({err})")))?;
        let mime = match format {
            image::ImageFormat::Png => "image/png",
            image::ImageFormat::Jpeg => "image/jpeg",
            other => {
                return Err(ImageFormatError(format!(
                    "{other:?} is not supported, send PNG or JPEG"
                )));
            }
        };
        let reader = image::ImageReader::with_format(std::io::Cursor::new(&*bytes), format);
        let (width, height) = reader
            .into_dimensions()
            .map_err(|err| ImageFormatError(format!("unreadable {mime}: {err}")))?;
        let sha256 = fingerprint([&*bytes]).into();
        Ok(Self {
            bytes,
            mime,
            sha256,
            width,
            height,
            pixels_sha256: Arc::default(),
        })
    }

    /// Hex SHA-256 of the decoded RGB pixels and the size: the same for an image
    /// encoded again (another PNG encoder, other compression) or sent as lossless
    /// JPEG of the same pixels, unlike [`sha256`](Self::sha256). Falls back to the
    /// bytes' hash when the pixels cannot be decoded.
    pub fn pixels_sha256(&self) -> &str {
        self.pixels_sha256
            .get_or_init(|| match image::load_from_memory(&self.bytes) {
                Ok(decoded) => {
                    let rgb = decoded.to_rgb8();
                    let size = [rgb.width().to_le_bytes(), rgb.height().to_le_bytes()].concat();
                    fingerprint([size.as_slice(), rgb.as_raw().as_slice()]).into()
                }
                Err(_) => Arc::clone(&self.sha256),
            })
    }

    /// The encoded bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// `image/png` or `image/jpeg`.
    pub fn mime(&self) -> &'static str {
        self.mime
    }

    /// Hex SHA-256 of the encoded bytes.
    pub fn sha256(&self) -> &str {
        &self.sha256
    }

    /// Width and height in pixels, from the header.
    pub fn dimensions(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The bytes in standard base64.
    pub fn base64(&self) -> String {
        base64::engine::general_purpose::STANDARD.encode(&self.bytes)
    }

    /// A `data:` URL, as OpenAI-compatible servers take images.
    pub fn data_url(&self) -> String {
        format!("data:{};base64,{}", self.mime, self.base64())
    }
}

impl std::fmt::Debug for PromptImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PromptImage")
            .field("mime", &self.mime)
            .field("bytes", &self.bytes.len())
            .field("size", &(self.width, self.height))
            .field("sha256", &self.sha256)
            .finish()
    }
}

/// One chat-style question: what the pipeline asks, whatever backend answers it.
#[derive(Debug, Clone)]
pub struct VlmQuery {
    /// The stage asking (metrics, cassette key, errors).
    pub stage: Stage,
    /// The version of the prompt templates that rendered this query.
    pub prompt_version: Arc<str>,
    /// System text, if the stage has one.
    pub system: Option<String>,
    /// User text.
    pub user: String,
    /// The image shown with the question.
    pub image: Option<PromptImage>,
}

impl VlmQuery {
    /// The cassette key of this query as `model` would answer it: a hash of stage,
    /// model, prompt version, system text, user text and the image's decoded pixels
    /// (so an image encoded again still finds its answers).
    pub fn fingerprint(&self, model: &str) -> String {
        fingerprint([
            self.stage.as_str().as_bytes(),
            model.as_bytes(),
            self.prompt_version.as_bytes(),
            self.system.as_deref().unwrap_or("").as_bytes(),
            self.user.as_bytes(),
            self.image
                .as_ref()
                .map_or("", PromptImage::pixels_sha256)
                .as_bytes(),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::ImageEncoder as _;

    pub(crate) fn tiny_png() -> Vec<u8> {
        let img = image::RgbImage::from_pixel(4, 3, image::Rgb([10, 20, 30]));
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png).unwrap();
        out.into_inner()
    }

    #[test]
    fn reads_png_header_and_builds_data_url() {
        let image = PromptImage::from_encoded(tiny_png()).unwrap();
        assert_eq!(image.mime(), "image/png");
        assert_eq!(image.dimensions(), (4, 3));
        assert!(image.data_url().starts_with("data:image/png;base64,iVBOR"));
    }

    #[test]
    fn rejects_non_images() {
        assert!(PromptImage::from_encoded(b"hello world".to_vec()).is_err());
        let gif = b"GIF89a\x01\x00\x01\x00\x00\x00\x00".to_vec();
        assert!(PromptImage::from_encoded(gif).is_err());
    }

    #[test]
    fn the_cassette_key_follows_the_pixels_not_the_encoding() {
        let query = |bytes: Vec<u8>| VlmQuery {
            stage: Stage::Subgoals,
            prompt_version: "v1".into(),
            system: None,
            user: "user".into(),
            image: Some(PromptImage::from_encoded(bytes).unwrap()),
        };
        // The same pixels, encoded with other settings: other bytes, the same key.
        let img = image::RgbImage::from_pixel(4, 3, image::Rgb([10, 20, 30]));
        let mut other = std::io::Cursor::new(Vec::new());
        image::codecs::png::PngEncoder::new_with_quality(
            &mut other,
            image::codecs::png::CompressionType::Best,
            image::codecs::png::FilterType::Paeth,
        )
        .write_image(img.as_raw(), 4, 3, image::ExtendedColorType::Rgb8)
        .unwrap();
        let (a, b) = (query(tiny_png()), query(other.into_inner()));
        assert_ne!(
            a.image.as_ref().unwrap().sha256(),
            b.image.as_ref().unwrap().sha256()
        );
        assert_eq!(a.fingerprint("m"), b.fingerprint("m"));
        let brighter = image::RgbImage::from_pixel(4, 3, image::Rgb([11, 20, 30]));
        let mut changed = std::io::Cursor::new(Vec::new());
        brighter
            .write_to(&mut changed, image::ImageFormat::Png)
            .unwrap();
        assert_ne!(
            a.fingerprint("m"),
            query(changed.into_inner()).fingerprint("m")
        );
    }

    #[test]
    fn fingerprint_depends_on_every_part() {
        let image = PromptImage::from_encoded(tiny_png()).unwrap();
        let base = VlmQuery {
            stage: Stage::Subgoals,
            prompt_version: "v1".into(),
            system: Some("sys".into()),
            user: "user".into(),
            image: Some(image),
        };
        let key = base.fingerprint("m");
        assert_ne!(key, base.fingerprint("other-model"));
        let mut changed = base.clone();
        changed.stage = Stage::Objects;
        assert_ne!(key, changed.fingerprint("m"));
        let mut changed = base.clone();
        changed.prompt_version = "v2".into();
        assert_ne!(key, changed.fingerprint("m"));
        let mut changed = base.clone();
        changed.image = None;
        assert_ne!(key, changed.fingerprint("m"));
        let mut changed = base.clone();
        changed.user.push('!');
        assert_ne!(key, changed.fingerprint("m"));
    }
}
