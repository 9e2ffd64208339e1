//! One question to the backend, counted on its stage and measured; a question whose
//! answer must parse is asked again with the reason when the answer is unreadable.

use minijinja::context;
use tokio::time::Instant;

use super::stages::VlmStages;
use crate::error::{SetupError, quote};
use crate::parse::ParseError;
use crate::prompts::Template;
use crate::query::{PromptImage, VlmQuery};
use crate::stage::Stage;
use crate::stage_run::StageRun;

impl VlmStages {
    pub(super) fn query(
        &self,
        stage: Stage,
        system: Option<String>,
        user: String,
        image: Option<&PromptImage>,
    ) -> VlmQuery {
        VlmQuery {
            stage,
            prompt_version: self.prompts.version().clone(),
            system,
            user,
            image: image.cloned(),
        }
    }

    /// One query, counted and measured.
    pub(super) async fn ask(&self, run: &StageRun, query: &VlmQuery) -> Result<String, SetupError> {
        run.count_query();
        let started = Instant::now();
        let result = self.backend.query(query).await;
        let outcome = result.as_ref().map_or_else(|err| err.outcome(), |_| "ok");
        crate::metrics::query(run.stage, self.backend.name(), outcome, started.elapsed());
        result.map_err(|source| SetupError::Backend {
            stage: run.stage,
            source,
        })
    }

    /// A query whose answer must parse; an unreadable answer is asked again with the
    /// reason, up to `answer_retries` times.
    pub(super) async fn ask_parsed<T>(
        &self,
        run: &StageRun,
        query: VlmQuery,
        parse: impl Fn(&str) -> Result<T, ParseError>,
    ) -> Result<T, SetupError> {
        let attempts = 1 + self.options.answer_retries;
        let mut current = query.clone();
        let mut attempt = 1;
        loop {
            let answer = self.ask(run, &current).await?;
            match parse(&answer) {
                Ok(value) => return Ok(value),
                Err(err) if attempt >= attempts => {
                    return Err(SetupError::Unparseable {
                        stage: run.stage,
                        attempts,
                        reason: err.to_string(),
                        quote: quote(&answer, 200),
                    });
                }
                Err(err) => {
                    tracing::debug!(stage = %run.stage, %err, "asking again after an unreadable answer");
                    current.user = self.prompts.render(
                        run.stage,
                        Template::AnswerRetry,
                        context! { prompt => &query.user, reason => err.to_string() },
                    )?;
                    attempt += 1;
                }
            }
        }
    }
}
