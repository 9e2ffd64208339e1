//! The prompt templates, one file per stage in this crate's `prompts/`, rendered with
//! minijinja. They are embedded at build time and may be overridden file by file from
//! a directory at run time. The prompt version (a hash of every template and of the
//! affordance language reference) keys the setup cache and the cassettes, so a changed
//! prompt never reuses answers to the old one. Everything it hashes is embedded from
//! the crates themselves, never from docs/: editing documentation changes no version.

use std::path::Path;
use std::sync::Arc;

use minijinja::{Environment, UndefinedBehavior};
use serde::Serialize;

use crate::config::LanguageReference;
use crate::error::SetupError;
use crate::fingerprint::fingerprint;
use crate::stage::Stage;

/// A template of a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Template {
    ObjectsCaption,
    ObjectsList,
    SubgoalsSystem,
    SubgoalsUser,
    InitialStatusSystem,
    InitialStatusUser,
    InitialStatusBatched,
    AffordanceSystem,
    AffordanceSatisfied,
    AffordanceUnsatisfied,
    AffordanceRepair,
    AnswerRetry,
    RecheckSom,
}

impl Template {
    /// Every template.
    pub const ALL: [Template; 13] = [
        Template::ObjectsCaption,
        Template::ObjectsList,
        Template::SubgoalsSystem,
        Template::SubgoalsUser,
        Template::InitialStatusSystem,
        Template::InitialStatusUser,
        Template::InitialStatusBatched,
        Template::AffordanceSystem,
        Template::AffordanceSatisfied,
        Template::AffordanceUnsatisfied,
        Template::AffordanceRepair,
        Template::AnswerRetry,
        Template::RecheckSom,
    ];

    /// The file name in the crate's `prompts/`.
    pub const fn file_name(self) -> &'static str {
        match self {
            Template::ObjectsCaption => "objects_caption.j2",
            Template::ObjectsList => "objects_list.j2",
            Template::SubgoalsSystem => "subgoals_system.j2",
            Template::SubgoalsUser => "subgoals_user.j2",
            Template::InitialStatusSystem => "initial_status_system.j2",
            Template::InitialStatusUser => "initial_status_user.j2",
            Template::InitialStatusBatched => "initial_status_batched.j2",
            Template::AffordanceSystem => "affordance_system.j2",
            Template::AffordanceSatisfied => "affordance_satisfied.j2",
            Template::AffordanceUnsatisfied => "affordance_unsatisfied.j2",
            Template::AffordanceRepair => "affordance_repair.j2",
            Template::AnswerRetry => "answer_retry.j2",
            Template::RecheckSom => "recheck_som.j2",
        }
    }

    const fn embedded(self) -> &'static str {
        match self {
            Template::ObjectsCaption => include_str!("../prompts/objects_caption.j2"),
            Template::ObjectsList => include_str!("../prompts/objects_list.j2"),
            Template::SubgoalsSystem => include_str!("../prompts/subgoals_system.j2"),
            Template::SubgoalsUser => include_str!("../prompts/subgoals_user.j2"),
            Template::InitialStatusSystem => {
                include_str!("../prompts/initial_status_system.j2")
            }
            Template::InitialStatusUser => include_str!("../prompts/initial_status_user.j2"),
            Template::InitialStatusBatched => {
                include_str!("../prompts/initial_status_batched.j2")
            }
            Template::AffordanceSystem => include_str!("../prompts/affordance_system.j2"),
            Template::AffordanceSatisfied => {
                include_str!("../prompts/affordance_satisfied.j2")
            }
            Template::AffordanceUnsatisfied => {
                include_str!("../prompts/affordance_unsatisfied.j2")
            }
            Template::AffordanceRepair => include_str!("../prompts/affordance_repair.j2"),
            Template::AnswerRetry => include_str!("../prompts/answer_retry.j2"),
            Template::RecheckSom => include_str!("../prompts/recheck_som.j2"),
        }
    }
}

/// The affordance language reference, shown verbatim to the VLM: the language crate's
/// own reference, checked there against the compiler.
pub const AFFORDANCE_LANGUAGE_REFERENCE: &str = t2reward_affordance::LANGUAGE_REFERENCE;

/// A prompt directory could not be used.
#[derive(Debug, thiserror::Error)]
pub enum PromptError {
    #[error("prompt file {path}: {message}")]
    Read { path: String, message: String },
    #[error("prompt template {name}: {message}")]
    Syntax { name: &'static str, message: String },
}

/// The rendered templates of every stage, and their version.
#[derive(Debug, Clone)]
pub struct PromptSet {
    env: Arc<Environment<'static>>,
    /// What the version hashes: each template's name and text, then the reference.
    parts: Arc<Vec<Vec<u8>>>,
    reference: LanguageReference,
    version: Arc<str>,
}

impl PromptSet {
    /// The templates built into the binary.
    pub fn embedded() -> Result<Self, PromptError> {
        Self::build(Template::ALL.map(|template| (template, template.embedded().to_owned())))
    }

    /// The embedded templates, each replaced by the same-named file in `dir` when
    /// there is one.
    pub fn with_overrides(dir: &Path) -> Result<Self, PromptError> {
        let mut sources = Vec::with_capacity(Template::ALL.len());
        for template in Template::ALL {
            let path = dir.join(template.file_name());
            let source = match std::fs::read_to_string(&path) {
                Ok(source) => source,
                Err(err) if err.kind() == std::io::ErrorKind::NotFound => {
                    template.embedded().to_owned()
                }
                Err(err) => {
                    return Err(PromptError::Read {
                        path: path.display().to_string(),
                        message: err.to_string(),
                    });
                }
            };
            sources.push((template, source));
        }
        Self::build(sources)
    }

    fn build(sources: impl IntoIterator<Item = (Template, String)>) -> Result<Self, PromptError> {
        let mut env = Environment::new();
        env.set_undefined_behavior(UndefinedBehavior::Strict);
        env.set_trim_blocks(true);
        env.set_lstrip_blocks(true);
        let mut parts: Vec<Vec<u8>> = Vec::new();
        for (template, source) in sources {
            parts.push(template.file_name().as_bytes().to_vec());
            parts.push(source.as_bytes().to_vec());
            env.add_template_owned(template.file_name(), source)
                .map_err(|err| PromptError::Syntax {
                    name: template.file_name(),
                    message: err.to_string(),
                })?;
        }
        let version = Self::version_of(&parts, LanguageReference::Full);
        Ok(Self {
            env: Arc::new(env),
            parts: Arc::new(parts),
            reference: LanguageReference::Full,
            version,
        })
    }

    fn version_of(templates: &[Vec<u8>], reference: LanguageReference) -> Arc<str> {
        let reference = [reference.text().as_bytes()];
        let hash = fingerprint(templates.iter().map(Vec::as_slice).chain(reference));
        hash[..16].into()
    }

    /// The same templates showing `reference` in the affordance prompts; the version
    /// changes with it, so cached plans of one are not served to the other.
    pub fn with_language_reference(self, reference: LanguageReference) -> Self {
        Self {
            version: Self::version_of(&self.parts, reference),
            reference,
            ..self
        }
    }

    /// The affordance language reference the affordance prompts show.
    pub fn language_reference(&self) -> &'static str {
        self.reference.text()
    }

    /// The prompt version: 16 hex digits of the templates' hash.
    pub fn version(&self) -> &Arc<str> {
        &self.version
    }

    /// Renders `template` for `stage` with `context`.
    pub fn render(
        &self,
        stage: Stage,
        template: Template,
        context: impl Serialize,
    ) -> Result<String, SetupError> {
        let error = |err: minijinja::Error| SetupError::Prompt {
            stage,
            template: template.file_name(),
            message: format!("{err:#}"),
        };
        let text = self
            .env
            .get_template(template.file_name())
            .map_err(error)?
            .render(context)
            .map_err(error)?;
        Ok(text.trim().to_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use minijinja::context;

    #[test]
    fn embedded_templates_render() {
        let prompts = PromptSet::embedded().unwrap();
        let text = prompts
            .render(
                Stage::Subgoals,
                Template::SubgoalsUser,
                context! { task => "Stack the blocks", objects => vec!["red cube", "blue cube"] },
            )
            .unwrap();
        assert!(text.contains("Task: Stack the blocks"));
        assert!(text.contains("Relevant Objects: red cube, blue cube"));
        assert!(text.contains("The black cube is on top of the blue cube."));
        let system = prompts
            .render(
                Stage::Affordances,
                Template::AffordanceSystem,
                context! { language_reference => AFFORDANCE_LANGUAGE_REFERENCE },
            )
            .unwrap();
        assert!(system.contains(AFFORDANCE_LANGUAGE_REFERENCE.trim()));
    }

    #[test]
    fn missing_variable_is_an_error_naming_the_template() {
        let prompts = PromptSet::embedded().unwrap();
        let err = prompts
            .render(
                Stage::InitialStatus,
                Template::InitialStatusUser,
                context! { task => "x" },
            )
            .unwrap_err();
        assert!(err.to_string().contains("initial_status_user.j2"), "{err}");
    }

    #[test]
    fn overrides_replace_one_file_and_change_the_version() {
        let dir = std::env::temp_dir().join(format!("t2reward-prompts-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("initial_status_user.j2"),
            "Is it so? {{ subgoal }}",
        )
        .unwrap();
        let embedded = PromptSet::embedded().unwrap();
        let custom = PromptSet::with_overrides(&dir).unwrap();
        assert_ne!(embedded.version(), custom.version());
        let text = custom
            .render(
                Stage::InitialStatus,
                Template::InitialStatusUser,
                context! { task => "t", subgoal => "s" },
            )
            .unwrap();
        assert_eq!(text, "Is it so? s");
        // Files not in the directory stay embedded.
        let caption = custom
            .render(
                Stage::Objects,
                Template::ObjectsCaption,
                context! { known_objects => Vec::<String>::new() },
            )
            .unwrap();
        assert!(caption.starts_with("This is a task related to robot arm manipulation."));
        std::fs::write(dir.join("initial_status_user.j2"), "{% if %}").unwrap();
        assert!(matches!(
            PromptSet::with_overrides(&dir),
            Err(PromptError::Syntax { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The files of `dir` and below whose name ends in `.rs`.
    fn rust_sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                rust_sources(&path, out);
            } else if path.extension().is_some_and(|ext| ext == "rs") {
                out.push(path);
            }
        }
    }

    #[test]
    fn the_version_hashes_the_crates_own_files() {
        let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut parts: Vec<Vec<u8>> = Vec::new();
        for template in Template::ALL {
            let file = std::fs::read(crate_dir.join("prompts").join(template.file_name())).unwrap();
            assert_eq!(
                file,
                template.embedded().as_bytes(),
                "{}",
                template.file_name()
            );
            parts.push(template.file_name().as_bytes().to_vec());
            parts.push(file);
        }
        let reference =
            std::fs::read(crate_dir.join("../affordance/language-reference.md")).unwrap();
        assert_eq!(reference, AFFORDANCE_LANGUAGE_REFERENCE.as_bytes());
        parts.push(reference);
        let version = &fingerprint(parts.iter().map(Vec::as_slice))[..16];
        assert_eq!(&**PromptSet::embedded().unwrap().version(), version);
    }

    #[test]
    fn nothing_is_embedded_from_outside_the_crates() {
        // The prompt version must not move when documentation does: the prompt crates
        // embed only files inside themselves.
        let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        for name in ["vlm", "affordance"] {
            let root = crates.join(name).canonicalize().unwrap();
            let mut sources = Vec::new();
            rust_sources(&root.join("src"), &mut sources);
            assert!(sources.len() > 5, "{name}: {sources:?}");
            for source in sources {
                let text = std::fs::read_to_string(&source).unwrap();
                for (at, _) in text.match_indices("include_str!(\"") {
                    let rest = &text[at + "include_str!(\"".len()..];
                    let path = &rest[..rest.find('"').unwrap()];
                    let embedded = source.parent().unwrap().join(path).canonicalize().unwrap();
                    assert!(
                        embedded.starts_with(&root),
                        "{} embeds {path}, outside the crate",
                        source.display()
                    );
                }
            }
        }
    }

    #[test]
    fn the_version_of_the_built_in_prompts() {
        // A prompt edit changes this on purpose: every recorded cassette and cached plan
        // is then stale, and should be recorded again.
        assert_eq!(
            &**PromptSet::embedded().unwrap().version(),
            "4de1b5a467126ff6"
        );
    }

    #[test]
    fn version_is_stable() {
        assert_eq!(
            PromptSet::embedded().unwrap().version(),
            PromptSet::embedded().unwrap().version()
        );
    }
}
