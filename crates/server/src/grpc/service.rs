//! The `t2reward.v1.RewardService` implementation: requests in, checked by
//! `validate`, episodes updated in `core`, replies out through `convert`; status codes
//! come from `status`.

use std::pin::Pin;
use std::sync::Arc;
use std::time::Instant;

use futures::Stream;
use t2reward_proto::v1 as pb;
use tokio::sync::{mpsc, oneshot};
use tokio_stream::StreamExt as _;
use tokio_stream::wrappers::ReceiverStream;
use tokio_util::sync::CancellationToken;
use tonic::{Request, Response, Status, Streaming};

use crate::config::Config;
use crate::core::episode::Episode;
use crate::core::error::{EndReason, ServiceError, echo};
use crate::core::frame::CheckedFrame;
use crate::core::registry::{EpisodeEntry, EpisodeId, EpisodeRegistry};
use crate::grpc::auth::Owner;
use crate::grpc::frame_pool::FramePool;
use crate::grpc::{batch, convert, deadline, setup, status, validate};
use crate::limits::RequestLimits;
use crate::metrics;
use crate::planners::Planners;

/// What every call shares.
#[derive(Debug)]
pub struct AppState {
    pub registry: EpisodeRegistry<Episode>,
    pub config: Config,
    /// Fires when the drain begins: no new episodes, existing ones carry on.
    pub draining: CancellationToken,
    /// Fires when open streams must finish their frame and end.
    pub stopping: CancellationToken,
    /// Where costly frame work runs.
    pub frame_pool: FramePool,
    /// The configured planner, and the rules planner a request may name.
    planners: Planners,
}

impl AppState {
    pub fn new(config: &Config) -> Result<Self, t2reward_vlm::config::VlmConfigError> {
        // Install the recorder before anything records.
        let _ = metrics::handle();
        Ok(Self {
            registry: EpisodeRegistry::new(
                config.episodes.max_open,
                config.episodes.remember_ended,
            ),
            planners: Planners::new(&config.vlm)?,
            config: config.clone(),
            draining: CancellationToken::new(),
            stopping: CancellationToken::new(),
            frame_pool: FramePool::for_this_machine(),
        })
    }

    /// New episodes and re-checks are refused once the drain begins.
    fn ensure_accepting(&self) -> Result<(), ServiceError> {
        if self.draining.is_cancelled() {
            Err(ServiceError::Draining)
        } else {
            Ok(())
        }
    }

    /// Frames are refused once streams have been told to stop.
    pub(crate) fn ensure_running(&self) -> Result<(), ServiceError> {
        if self.stopping.is_cancelled() {
            Err(ServiceError::Draining)
        } else {
            Ok(())
        }
    }

    pub(crate) fn episode(
        &self,
        id: &str,
        owner: u64,
    ) -> Result<Arc<EpisodeEntry<Episode>>, ServiceError> {
        self.registry.get(EpisodeId::parse(id)?, owner)
    }

    /// Closes every episode left at shutdown; returns how many there were.
    pub fn close_all(&self) -> usize {
        let drained = self.registry.drain();
        if !drained.is_empty() {
            metrics::episodes_closed("shutdown", drained.len());
        }
        drained.len()
    }
}

/// Closes episodes nobody has called for longer than the idle timeout.
pub async fn sweep_idle(state: Arc<AppState>) {
    let settings = &state.config.episodes;
    let mut tick = tokio::time::interval(settings.sweep_interval);
    loop {
        tick.tick().await;
        let expired = state.registry.sweep(settings.idle_timeout);
        if !expired.is_empty() {
            tracing::info!(count = expired.len(), "idle episodes expired");
            metrics::episodes_closed(EndReason::Expired.as_str(), expired.len());
        }
    }
}

/// Turns the call's result into a reply (its duration is the accounting layer's).
fn finish<T>(method: &'static str, result: Result<T, ServiceError>) -> Result<Response<T>, Status> {
    match result {
        Ok(reply) => Ok(Response::new(reply)),
        Err(error) => {
            tracing::debug!(method, %error, "call failed");
            Err(error.into())
        }
    }
}

/// The gRPC service.
#[derive(Debug)]
pub struct RewardApi {
    state: Arc<AppState>,
}

impl RewardApi {
    pub fn new(state: Arc<AppState>) -> Self {
        Self { state }
    }

    async fn open(
        &self,
        owner: u64,
        deadline: tokio::time::Instant,
        request: pb::OpenEpisodeRequest,
    ) -> Result<pb::OpenEpisodeResponse, ServiceError> {
        self.state.ensure_accepting()?;
        let reservation = self.state.registry.reserve()?;
        let planner = self
            .state
            .planners
            .named("vlm_backend", &request.vlm_backend)?;
        let task = request.task.clone();
        let (episode, setup) = setup::open_episode(
            planner.as_ref(),
            request,
            &self.state.config.limits,
            &self.state.config.filter,
            deadline,
        )
        .await?;
        let mut reply = pb::OpenEpisodeResponse {
            episode_id: String::new(),
            plan: Some(convert::plan(episode.plan())),
            setup: Some(convert::setup_report(&setup)),
            filter: Some(convert::episode_filter_settings(&episode)),
            image_size: Some(convert::image_size(episode.image())),
        };
        let entry = self.state.registry.insert(reservation, owner, episode);
        reply.episode_id = entry.id().to_string();
        metrics::episode_opened();
        // The task is the client's text: logged escaped, so that a newline in it cannot
        // forge a log line.
        tracing::info!(episode = %entry.id(), ?task, queries = setup.queries, "episode opened");
        Ok(reply)
    }

    /// Opens every entry's episode, the setups running concurrently; each entry gets
    /// its own result.
    async fn open_many(
        &self,
        owner: u64,
        deadline: tokio::time::Instant,
        request: pb::OpenEpisodesRequest,
    ) -> Result<pb::OpenEpisodesResponse, ServiceError> {
        validate::count(
            crate::core::error::FieldPath::new("episodes"),
            request.episodes.len(),
            self.state.config.limits.max_open_per_request,
        )?;
        self.state.ensure_accepting()?;
        let opened = futures::future::join_all(
            request
                .episodes
                .into_iter()
                .map(|entry| self.open(owner, deadline, entry)),
        )
        .await;
        let results = opened
            .into_iter()
            .map(|result| match result {
                Ok(episode) => pb::OpenResult {
                    episode: Some(episode),
                    error: None,
                },
                Err(error) => pb::OpenResult {
                    episode: None,
                    error: Some(entry_error(&error)),
                },
            })
            .collect();
        Ok(pb::OpenEpisodesResponse { results })
    }

    async fn recheck(
        &self,
        owner: u64,
        deadline: tokio::time::Instant,
        request: pb::RecheckRequest,
    ) -> Result<pb::RecheckResponse, ServiceError> {
        self.state.ensure_accepting()?;
        let entry = self.state.episode(&request.episode_id, owner)?;
        let limits = &self.state.config.limits;
        let image = validate::recheck_image(request.image, limits)?;
        validate::recheck_detections(&request.detections, limits)?;
        // Snapshot under the lock, ask the VLM without it, apply under it again.
        let (check, generation) = {
            let episode = entry.lock();
            let objects = &episode.plan().objects;
            let boxes = validate::detections(
                &request.detections,
                &crate::core::error::FieldPath::new("detections"),
                episode.image(),
                limits.max_label_bytes,
                validate::Naming::LabelsOrIndex {
                    objects: objects.len(),
                },
            )?
            .iter()
            .filter_map(|d| d.to_owned_detection(objects))
            .collect();
            (
                episode.recheck_request(image, boxes),
                episode.plan_generation(),
            )
        };
        let check = t2reward_vlm::planner::RecheckRequest {
            deadline,
            limits: self.state.config.limits.plan_limits(),
            ..check
        };
        let planner = self.state.planners.configured();
        let outcome = planner.recheck(&check).await.map_err(ServiceError::Setup)?;
        // A revised plan is as untrusted as the first one: the same bounds hold.
        setup::check_plan(&outcome.plan, limits)?;
        let mut episode = entry.lock();
        if episode.plan_generation() != generation {
            return Err(ServiceError::Aborted(
                "the plan changed during this re-check (another Recheck finished first)".into(),
            ));
        }
        if outcome.changed {
            episode.replan(outcome.plan.clone(), &outcome.previous)?;
            tracing::info!(episode = %entry.id(), added = ?outcome.added_objects, "plan revised by re-check");
        }
        let previous_subgoal = if outcome.changed {
            outcome
                .previous
                .iter()
                .map(|p| p.and_then(|i| i32::try_from(i).ok()).unwrap_or(-1))
                .collect()
        } else {
            (0..episode.plan().subgoals.len())
                .map(|i| i32::try_from(i).unwrap_or(-1))
                .collect()
        };
        Ok(pb::RecheckResponse {
            previous_subgoal,
            changed: outcome.changed,
            added_objects: outcome.added_objects,
            plan: Some(convert::plan(episode.plan())),
            setup: Some(convert::setup_report(&outcome.report)),
        })
    }

    fn get(
        &self,
        owner: u64,
        request: &pb::GetEpisodeRequest,
    ) -> Result<pb::GetEpisodeResponse, ServiceError> {
        let entry = self
            .state
            .registry
            .peek(EpisodeId::parse(&request.episode_id)?, owner)?;
        let mut reply = convert::describe(&entry.lock(), request.include_trace);
        reply.episode_id = entry.id().to_string();
        reply.age_seconds = entry.age().as_secs_f64();
        reply.idle_seconds = entry.idle().as_secs_f64();
        Ok(reply)
    }

    fn close(
        &self,
        owner: u64,
        request: &pb::CloseEpisodeRequest,
    ) -> Result<pb::CloseEpisodeResponse, ServiceError> {
        let id = EpisodeId::parse(&request.episode_id)?;
        let entry = self.state.registry.remove(id, owner, EndReason::Closed)?;
        metrics::episodes_closed(EndReason::Closed.as_str(), 1);
        let mut summary = convert::summary(&entry.lock());
        summary.duration_seconds = entry.age().as_secs_f64();
        tracing::info!(episode = %id, total_reward = summary.total_reward, frames = summary.frames, "episode closed");
        Ok(pb::CloseEpisodeResponse {
            summary: Some(summary),
        })
    }

    async fn push(
        &self,
        owner: u64,
        request: pb::PushFramesRequest,
    ) -> Result<pb::PushFramesResponse, ServiceError> {
        self.state.ensure_running()?;
        validate::count(
            crate::core::error::FieldPath::new("frames"),
            request.frames.len(),
            self.state.config.limits.max_frames_per_request,
        )?;
        let entry = self.state.episode(&request.episode_id, owner)?;
        let cost = entry
            .lock()
            .frame_cost()
            .0
            .saturating_mul(request.frames.len() as u64);
        // Cancelled when this call's future is dropped (the client cancelled or its
        // deadline passed), so that a batch on the blocking pool stops with it.
        let cancelled = CancellationToken::new();
        let _cancel_on_drop = cancelled.clone().drop_guard();
        let state = Arc::clone(&self.state);
        self.state
            .frame_pool
            .run(cost, move || {
                push_batch(&state, &entry, owner, &request.frames, &cancelled)
            })
            .await?
    }
}

/// Applies a PushFrames batch frame by frame, taking the episode's lock for each frame
/// only, and stops between frames once the call is cancelled, the episode has ended or
/// the server is stopping.
fn push_batch(
    state: &AppState,
    entry: &EpisodeEntry<Episode>,
    owner: u64,
    frames: &[pb::Frame],
    cancelled: &CancellationToken,
) -> Result<pb::PushFramesResponse, ServiceError> {
    let mut updates = Vec::new();
    for frame in frames {
        if cancelled.is_cancelled() {
            return Err(ServiceError::Aborted("the call was cancelled".into()));
        }
        state.ensure_running()?;
        if entry.is_ended() {
            return Err(state.registry.gone(entry, owner));
        }
        if let Some(update) = apply_frame(&mut entry.lock(), frame, &state.config.limits)? {
            updates.push(update);
        }
    }
    let episode = entry.lock();
    Ok(pb::PushFramesResponse {
        updates,
        h_hat: episode.h_hat().to_vec(),
        frames_seen: episode.frames_seen(),
    })
}

/// One entry's failure, as the whole call would have ended with it.
pub fn entry_error(error: &ServiceError) -> pb::EntryError {
    pb::EntryError {
        code: status::code(error) as i32,
        message: error.to_string(),
        kind: status::kind(error).to_owned(),
    }
}

/// Checks one frame against the episode's image and `limits`, applies it and renders
/// its decision, counting it in the metrics.
pub fn apply_frame(
    episode: &mut Episode,
    frame: &pb::Frame,
    limits: &RequestLimits,
) -> Result<Option<pb::RewardUpdate>, ServiceError> {
    let started = Instant::now();
    let objects = episode.plan().objects.len();
    let detections = validate::frame_detections(frame, episode.image(), objects, limits)?;
    let checked = CheckedFrame {
        index: frame.index,
        decision: frame.decision,
        detections: &detections,
    };
    let update = episode.apply(&checked)?.map(|d| convert::reward_update(&d));
    metrics::frame_applied(update.is_some(), started.elapsed());
    Ok(update)
}

type UpdateStream = Pin<Box<dyn Stream<Item = Result<pb::RewardUpdate, Status>> + Send + 'static>>;
type BatchStream =
    Pin<Box<dyn Stream<Item = Result<pb::StepBatchResponse, Status>> + Send + 'static>>;

/// A reply stream fed by a task: the replies from `rx`, then the final status from
/// `end` if the task sent one. The status has its own slot, so that ending a stream
/// whose client reads nothing never waits for room among its replies.
fn reply_stream<T: Send + 'static>(
    rx: mpsc::Receiver<T>,
    end: oneshot::Receiver<Status>,
) -> Pin<Box<dyn Stream<Item = Result<T, Status>> + Send + 'static>> {
    let replies = futures::StreamExt::map(ReceiverStream::new(rx), Ok);
    let end = futures::StreamExt::filter_map(futures::stream::once(end), |end| {
        std::future::ready(end.ok().map(Err))
    });
    Box::pin(futures::StreamExt::chain(replies, end))
}

/// Replies a stream keeps buffered before it stops reading frames (back-pressure on a
/// client that does not read its rewards).
const STREAM_BUFFER: usize = 64;
/// The same for StepBatch, whose replies are whole batches.
const BATCH_BUFFER: usize = 4;

#[tonic::async_trait]
impl pb::reward_service_server::RewardService for RewardApi {
    async fn open_episode(
        &self,
        request: Request<pb::OpenEpisodeRequest>,
    ) -> Result<Response<pb::OpenEpisodeResponse>, Status> {
        let owner = Owner::of(&request);
        let deadline = deadline::deadline(&request, self.state.config.episodes.setup_timeout);
        let result = self.open(owner, deadline, request.into_inner()).await;
        finish("OpenEpisode", result)
    }

    type StreamFramesStream = UpdateStream;

    async fn stream_frames(
        &self,
        request: Request<Streaming<pb::StreamFramesRequest>>,
    ) -> Result<Response<Self::StreamFramesStream>, Status> {
        if let Err(error) = self.state.ensure_running() {
            return finish("StreamFrames", Err(error));
        }
        let owner = Owner::of(&request);
        let mut inbound = request.into_inner();
        let (tx, rx) = mpsc::channel(STREAM_BUFFER);
        let (end_tx, end_rx) = oneshot::channel::<Status>();
        let state = Arc::clone(&self.state);
        tokio::spawn(async move {
            if let Err(error) = run_stream(&state, owner, &mut inbound, &tx).await {
                tracing::debug!(method = "StreamFrames", %error, "call failed");
                let _ = end_tx.send(error.into());
            }
        });
        Ok(Response::new(reply_stream(rx, end_rx)))
    }

    type StepBatchStream = BatchStream;

    async fn step_batch(
        &self,
        request: Request<Streaming<pb::StepBatchRequest>>,
    ) -> Result<Response<Self::StepBatchStream>, Status> {
        if let Err(error) = self.state.ensure_running() {
            return finish("StepBatch", Err(error));
        }
        let owner = Owner::of(&request);
        let mut inbound = request.into_inner();
        let (tx, rx) = mpsc::channel(BATCH_BUFFER);
        let (end_tx, end_rx) = oneshot::channel::<Status>();
        let state = Arc::clone(&self.state);
        tokio::spawn(async move {
            if let Err(error) = batch::run(&state, owner, &mut inbound, &tx).await {
                tracing::debug!(method = "StepBatch", %error, "call failed");
                let _ = end_tx.send(error.into());
            }
        });
        Ok(Response::new(reply_stream(rx, end_rx)))
    }

    async fn open_episodes(
        &self,
        request: Request<pb::OpenEpisodesRequest>,
    ) -> Result<Response<pb::OpenEpisodesResponse>, Status> {
        let owner = Owner::of(&request);
        let deadline = deadline::deadline(&request, self.state.config.episodes.setup_timeout);
        let result = self.open_many(owner, deadline, request.into_inner()).await;
        finish("OpenEpisodes", result)
    }

    async fn push_frames(
        &self,
        request: Request<pb::PushFramesRequest>,
    ) -> Result<Response<pb::PushFramesResponse>, Status> {
        let owner = Owner::of(&request);
        let received = Instant::now();
        let frames = request.get_ref().frames.len();
        let result = self.push(owner, request.into_inner()).await;
        if result.is_ok() {
            metrics::frame_latency(metrics::FramePath::Push, frames, received.elapsed());
        }
        finish("PushFrames", result)
    }

    async fn recheck(
        &self,
        request: Request<pb::RecheckRequest>,
    ) -> Result<Response<pb::RecheckResponse>, Status> {
        let owner = Owner::of(&request);
        let deadline = deadline::deadline(&request, self.state.config.episodes.setup_timeout);
        let result = self.recheck(owner, deadline, request.into_inner()).await;
        finish("Recheck", result)
    }

    async fn get_episode(
        &self,
        request: Request<pb::GetEpisodeRequest>,
    ) -> Result<Response<pb::GetEpisodeResponse>, Status> {
        let owner = Owner::of(&request);
        let result = self.get(owner, request.get_ref());
        finish("GetEpisode", result)
    }

    async fn close_episode(
        &self,
        request: Request<pb::CloseEpisodeRequest>,
    ) -> Result<Response<pb::CloseEpisodeResponse>, Status> {
        let owner = Owner::of(&request);
        let result = self.close(owner, request.get_ref());
        finish("CloseEpisode", result)
    }
}

/// The stream's episode, once it has ended; never before the stream names one.
async fn ended(entry: Option<&EpisodeEntry<Episode>>) -> &EpisodeEntry<Episode> {
    match entry {
        Some(entry) => {
            entry.ended().await;
            entry
        }
        None => std::future::pending().await,
    }
}

/// Reads frames until the client ends the stream, an error, or shutdown. On shutdown
/// the frame being applied is finished and answered, then the stream ends with
/// UNAVAILABLE so the client knows to reconnect elsewhere.
async fn run_stream(
    state: &Arc<AppState>,
    owner: u64,
    inbound: &mut Streaming<pb::StreamFramesRequest>,
    tx: &mpsc::Sender<pb::RewardUpdate>,
) -> Result<(), ServiceError> {
    let mut entry: Option<Arc<EpisodeEntry<Episode>>> = None;
    loop {
        let message = tokio::select! {
            biased;
            () = state.stopping.cancelled() => return Err(ServiceError::Draining),
            // The registry is the one source of liveness: a closed or expired episode
            // ends its stream at once, and the stream lets go of its memory.
            gone = ended(entry.as_deref()) => return Err(state.registry.gone(gone, owner)),
            message = inbound.next() => message,
        };
        let received = Instant::now();
        let Some(request) = status::stream_message(message)? else {
            return Ok(());
        };
        let episode = match &entry {
            Some(open) => {
                if !request.episode_id.is_empty() && request.episode_id != open.id().to_string() {
                    return Err(ServiceError::invalid(
                        "episode_id",
                        format!(
                            "a stream serves one episode ({}); got {}",
                            open.id(),
                            echo(&request.episode_id)
                        ),
                    ));
                }
                open.touch();
                Arc::clone(open)
            }
            None => {
                if request.episode_id.is_empty() {
                    return Err(ServiceError::invalid(
                        "episode_id",
                        "the first message of a stream must name the episode",
                    ));
                }
                let open = state.episode(&request.episode_id, owner)?;
                entry = Some(Arc::clone(&open));
                open
            }
        };
        let frame = request
            .frame
            .ok_or_else(|| ServiceError::invalid("frame", "each message must carry a frame"))?;
        let cost = episode.lock().frame_cost().0;
        let update = {
            let state = Arc::clone(state);
            state
                .frame_pool
                .clone()
                .run(cost, move || {
                    apply_frame(&mut episode.lock(), &frame, &state.config.limits)
                })
                .await??
        };
        if let Some(update) = update {
            // A client that does not read its rewards holds back its own stream only;
            // the episode ending or the server stopping still end it.
            tokio::select! {
                biased;
                sent = tx.send(update) => if sent.is_err() {
                    // The client stopped listening; its episode stays open for it.
                    return Ok(());
                } else {
                    metrics::frame_latency(metrics::FramePath::Stream, 1, received.elapsed());
                },
                () = state.stopping.cancelled() => return Err(ServiceError::Draining),
                gone = ended(entry.as_deref()) => return Err(state.registry.gone(gone, owner)),
            }
        }
    }
}
