//! The setup cache: the subgoals and affordance sources planned for a (task, object
//! set, model, prompt version) are reused by later episodes, which then pay only for
//! object detection and the initial-status VQA. Each stage's answer is also kept as
//! soon as that stage succeeds (the object list by first image, the subgoals by task
//! and objects), so a setup that fails at a later stage is retried from there.
//! Bounded (moka, least recently used evicted); the server recompiles the sources per
//! episode against its image size.

use std::collections::BTreeSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::plan::SubgoalSpec;

/// What a cache entry is keyed by.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct SetupCacheKey {
    task: String,
    objects: BTreeSet<String>,
    model: String,
    prompt_version: String,
}

impl SetupCacheKey {
    /// The key for `task` (whitespace-trimmed) over `objects` (order ignored).
    pub fn new<S: AsRef<str>>(
        task: &str,
        objects: impl IntoIterator<Item = S>,
        model: &str,
        prompt_version: &str,
    ) -> Self {
        Self {
            task: task.split_whitespace().collect::<Vec<_>>().join(" "),
            objects: objects.into_iter().map(|o| o.as_ref().to_owned()).collect(),
            model: model.to_owned(),
            prompt_version: prompt_version.to_owned(),
        }
    }
}

/// What a cached object list is keyed by: the same first image (by its pixels) with
/// the same detection labels, task, model and prompts lists the same objects.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ObjectsKey {
    image: String,
    labels: BTreeSet<String>,
    task: String,
    model: String,
    prompt_version: String,
}

impl ObjectsKey {
    pub fn new<S: AsRef<str>>(
        image_pixels_sha256: &str,
        labels: impl IntoIterator<Item = S>,
        task: &str,
        model: &str,
        prompt_version: &str,
    ) -> Self {
        Self {
            image: image_pixels_sha256.to_owned(),
            labels: labels.into_iter().map(|l| l.as_ref().to_owned()).collect(),
            task: task.split_whitespace().collect::<Vec<_>>().join(" "),
            model: model.to_owned(),
            prompt_version: prompt_version.to_owned(),
        }
    }
}

/// A cached plan: subgoals and one affordance source per subgoal.
#[derive(Debug, Clone, PartialEq)]
pub struct CachedPlan {
    pub subgoals: Vec<SubgoalSpec>,
    pub affordances: Vec<String>,
}

/// Hit and miss counts since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CacheStats {
    pub hits: u64,
    pub misses: u64,
}

/// The bounded cache of plans.
#[derive(Debug)]
pub struct SetupCache {
    plans: moka::future::Cache<SetupCacheKey, Arc<CachedPlan>>,
    /// The objects stage's answers: a repeat episode of a scene skips its caption and
    /// object list too.
    objects: moka::future::Cache<ObjectsKey, Arc<Vec<String>>>,
    /// The subgoals stage's answers, kept as soon as the stage succeeds: a setup that
    /// fails later (its affordances, a deadline) is retried without asking again.
    subgoals: moka::future::Cache<SetupCacheKey, Arc<Vec<SubgoalSpec>>>,
    hits: AtomicU64,
    misses: AtomicU64,
}

impl SetupCache {
    /// A cache of at most `capacity` plans; 0 disables caching.
    pub fn new(capacity: u64) -> Self {
        Self {
            plans: moka::future::Cache::new(capacity),
            objects: moka::future::Cache::new(capacity),
            subgoals: moka::future::Cache::new(capacity),
            hits: AtomicU64::new(0),
            misses: AtomicU64::new(0),
        }
    }

    /// The plan for `key`, counting a hit or a miss.
    pub async fn get(&self, key: &SetupCacheKey) -> Option<Arc<CachedPlan>> {
        let found = self.plans.get(key).await;
        let counter = if found.is_some() {
            &self.hits
        } else {
            &self.misses
        };
        counter.fetch_add(1, Ordering::Relaxed);
        crate::metrics::cache(found.is_some());
        found
    }

    /// Stores the plan for `key`.
    pub async fn insert(&self, key: SetupCacheKey, plan: CachedPlan) {
        self.plans.insert(key, Arc::new(plan)).await;
    }

    /// The object list for `key`, if one was stored.
    pub async fn objects(&self, key: &ObjectsKey) -> Option<Arc<Vec<String>>> {
        self.objects.get(key).await
    }

    /// Stores the object list for `key`.
    pub async fn insert_objects(&self, key: ObjectsKey, objects: Vec<String>) {
        self.objects.insert(key, Arc::new(objects)).await;
    }

    /// The subgoals stage's answer for `key`, if one was stored.
    pub async fn subgoals(&self, key: &SetupCacheKey) -> Option<Arc<Vec<SubgoalSpec>>> {
        self.subgoals.get(key).await
    }

    /// Stores the subgoals stage's answer for `key`.
    pub async fn insert_subgoals(&self, key: SetupCacheKey, subgoals: Vec<SubgoalSpec>) {
        self.subgoals.insert(key, Arc::new(subgoals)).await;
    }

    /// Hits and misses so far.
    pub fn stats(&self) -> CacheStats {
        CacheStats {
            hits: self.hits.load(Ordering::Relaxed),
            misses: self.misses.load(Ordering::Relaxed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> CachedPlan {
        CachedPlan {
            subgoals: vec![SubgoalSpec {
                text: "The red cube is inside the red bowl.".into(),
                target: "red cube".into(),
                references: vec!["red bowl".into()],
            }],
            affordances: vec!["def satisfied(boxes):\n    return workspace()".into()],
        }
    }

    #[tokio::test]
    async fn keyed_by_task_objects_model_and_version() {
        let cache = SetupCache::new(16);
        let key = SetupCacheKey::new(
            "Put  the cube in the bowl",
            ["red cube", "red bowl"],
            "m",
            "v1",
        );
        assert!(cache.get(&key).await.is_none());
        cache.insert(key, plan()).await;
        let same = SetupCacheKey::new(
            " Put the cube in the bowl ",
            ["red bowl", "red cube"],
            "m",
            "v1",
        );
        assert_eq!(*cache.get(&same).await.unwrap(), plan());
        for other in [
            SetupCacheKey::new("Put the cube in the bowl", ["red cube"], "m", "v1"),
            SetupCacheKey::new(
                "Put the cube in the bowl",
                ["red cube", "red bowl"],
                "m2",
                "v1",
            ),
            SetupCacheKey::new(
                "Put the cube in the bowl",
                ["red cube", "red bowl"],
                "m",
                "v2",
            ),
            SetupCacheKey::new(
                "Put the cube in the red bowl",
                ["red cube", "red bowl"],
                "m",
                "v1",
            ),
        ] {
            assert!(cache.get(&other).await.is_none());
        }
        assert_eq!(cache.stats(), CacheStats { hits: 1, misses: 5 });
    }

    #[tokio::test]
    async fn capacity_zero_keeps_nothing() {
        let cache = SetupCache::new(0);
        let key = SetupCacheKey::new("t", ["a"], "m", "v");
        cache.insert(key.clone(), plan()).await;
        cache.plans.run_pending_tasks().await;
        assert!(cache.get(&key).await.is_none());
    }
}
