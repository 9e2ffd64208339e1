//! Stage 4 against the VLM: per subgoal, concurrently, `satisfied` and then
//! `unsatisfied` with `satisfied` shown. Each answer is compiled by
//! `t2reward-affordance` before it is accepted; a compile error (or a program over the
//! length limit) is sent back as a repair prompt.

use futures::future::try_join_all;
use minijinja::context;
use t2reward_affordance::{ImageSize, LabelTable};

use super::stages::VlmStages;
use super::text::only_function;
use crate::affordance_check;
use crate::error::{SetupError, quote};
use crate::parse;
use crate::pipeline::SubgoalInput;
use crate::plan::SubgoalSpec;
use crate::prompts::Template;
use crate::query::PromptImage;
use crate::stage_run::StageRun;

/// What the affordance stage needs about the episode.
struct AffordanceScene<'a> {
    task: &'a str,
    image: Option<&'a PromptImage>,
    labels: &'a LabelTable,
    image_size: ImageSize,
    /// Longest program (both functions) accepted.
    max_bytes: usize,
}

impl VlmStages {
    /// The affordance program of every subgoal, concurrently.
    pub(super) async fn ask_affordances(
        &self,
        run: &StageRun,
        at: &SubgoalInput<'_>,
    ) -> Result<Vec<String>, SetupError> {
        let scene = AffordanceScene {
            task: at.input.task,
            image: at.input.image,
            labels: at.labels,
            image_size: at.input.image_size,
            max_bytes: at.input.limits.max_affordance_bytes,
        };
        let system = self.prompts.render(
            run.stage,
            Template::AffordanceSystem,
            context! { language_reference => self.prompts.language_reference() },
        )?;
        try_join_all(
            at.specs
                .iter()
                .enumerate()
                .map(|(index, subgoal)| self.affordance(run, &scene, &system, index, subgoal)),
        )
        .await
    }

    /// One subgoal's program: `satisfied`, then `unsatisfied` with `satisfied` shown.
    async fn affordance(
        &self,
        run: &StageRun,
        scene: &AffordanceScene<'_>,
        system: &str,
        index: usize,
        subgoal: &SubgoalSpec,
    ) -> Result<String, SetupError> {
        let labels: Vec<&str> = scene.labels.labels().iter().map(String::as_str).collect();
        let base = context! {
            task => scene.task,
            subgoal => &subgoal.text,
            target => &subgoal.target,
            references => &subgoal.references,
            labels => labels,
            width => scene.image_size.width,
            height => scene.image_size.height,
        };
        match self
            .vlm_programs(run, scene, system, index, subgoal, &base)
            .await
        {
            Err(SetupError::AffordanceRejected {
                function,
                attempts,
                message,
                ..
            }) if let Some(program) = fallback_program(scene, subgoal) => {
                run.warn(format!(
                    "subgoal {index}: the VLM's `{function}` still failed to compile after \
                     {attempts} attempt(s) ({message}); using the rules planner's program \
                     for its relation instead"
                ));
                Ok(program)
            }
            other => other,
        }
    }

    /// Both functions written by the VLM, each repaired until it compiles.
    async fn vlm_programs(
        &self,
        run: &StageRun,
        scene: &AffordanceScene<'_>,
        system: &str,
        index: usize,
        subgoal: &SubgoalSpec,
        base: &minijinja::Value,
    ) -> Result<String, SetupError> {
        let satisfied_prompt =
            self.prompts
                .render(run.stage, Template::AffordanceSatisfied, base.clone())?;
        let satisfied = self
            .program(
                run,
                scene,
                system,
                satisfied_prompt,
                index,
                subgoal,
                "satisfied",
                "",
                base,
            )
            .await?;
        let unsatisfied_prompt = self.prompts.render(
            run.stage,
            Template::AffordanceUnsatisfied,
            context! { satisfied => &satisfied, ..base.clone() },
        )?;
        let unsatisfied = self
            .program(
                run,
                scene,
                system,
                unsatisfied_prompt,
                index,
                subgoal,
                "unsatisfied",
                &satisfied,
                base,
            )
            .await?;
        Ok(format!("{satisfied}\n\n{unsatisfied}"))
    }

    /// Asks for `function`, compiles it (after `prefix`, the functions already
    /// accepted), and sends compile errors back as repair prompts.
    #[allow(clippy::too_many_arguments)]
    async fn program(
        &self,
        run: &StageRun,
        scene: &AffordanceScene<'_>,
        system: &str,
        prompt: String,
        index: usize,
        subgoal: &SubgoalSpec,
        function: &'static str,
        prefix: &str,
        base: &minijinja::Value,
    ) -> Result<String, SetupError> {
        let attempts = 1 + self.options.repair_attempts;
        let mut query = self.query(run.stage, Some(system.to_owned()), prompt, scene.image);
        for attempt in 1..=attempts {
            let answer = self.ask(run, &query).await?;
            let (code, error) = match parse::code_block(&answer) {
                Ok(code) => {
                    let code = only_function(&code, function);
                    let whole = if prefix.is_empty() {
                        code.clone()
                    } else {
                        format!("{prefix}\n\n{code}")
                    };
                    let checked = if whole.len() > scene.max_bytes {
                        Err(format!(
                            "the program is {} bytes long, at most {} allowed: write it shorter",
                            whole.len(),
                            scene.max_bytes
                        ))
                    } else {
                        affordance_check::check_all(
                            &whole,
                            scene.labels,
                            &subgoal.target,
                            scene.image_size,
                        )
                    };
                    match checked {
                        Ok(()) => {
                            if attempt > 1 {
                                run.warn(format!(
                                    "subgoal {index}: `{function}` compiled after {} repair(s)",
                                    attempt - 1
                                ));
                            }
                            return Ok(code);
                        }
                        Err(err) => (code, err),
                    }
                }
                Err(err) => (quote(&answer, 2000), err.to_string()),
            };
            if attempt == attempts {
                return Err(SetupError::AffordanceRejected {
                    subgoal: index,
                    function,
                    attempts,
                    message: error,
                });
            }
            query.user = self.prompts.render(
                run.stage,
                Template::AffordanceRepair,
                // The repair is a new question: it carries the task, the subgoal and
                // the labels again.
                context! { function => function, program => code, error => error, ..base.clone() },
            )?;
        }
        // The loop returns on its last attempt.
        Err(SetupError::AffordanceRejected {
            subgoal: index,
            function,
            attempts,
            message: "no attempt made".into(),
        })
    }
}

/// The rules planner's program for the subgoal's relation, if it knows the relation
/// and the program keeps within the plan's size limit and compiles against its labels.
fn fallback_program(scene: &AffordanceScene<'_>, subgoal: &SubgoalSpec) -> Option<String> {
    let relation = crate::rules::relation::Relation::from_subgoal(
        &subgoal.text,
        &subgoal.target,
        &subgoal.references,
    )?;
    let program = relation.program();
    if program.len() > scene.max_bytes {
        return None;
    }
    affordance_check::check(&program, scene.labels, &subgoal.target, scene.image_size)
        .ok()
        .map(|()| program)
}
