//! Matching the object names a VLM writes ("a red block", "the grey tray", "red
//! bowls", "the round green bowl") to the plan's labels ("red cube", "gray tray", "red
//! bowl", "green bowl"): exact after normalisation (case, articles, plurals, block =
//! cube), else fuzzy by edit distance, else by head noun (the last word) with the
//! label's other words among the name's, or only descriptive words (colours, sizes,
//! materials) left out when one label alone fits. Every match but an exact one is
//! warned about in the setup report.

/// The similarity (normalised Levenshtein on the normalised words) a fuzzy match needs.
pub const FUZZY_THRESHOLD: f64 = 0.8;

/// The similarity reported for a match by head noun: below 1, so it is warned about.
pub const HEAD_NOUN_SIMILARITY: f64 = 0.9;

/// Colour words: a name's colour that a label lacks makes it another object.
const COLOURS: &[&str] = &[
    "red", "green", "blue", "yellow", "gray", "white", "black", "orange", "purple", "pink",
    "brown", "silver", "gold", "golden", "cyan", "magenta",
];

/// Words that describe an object without naming it: a name may leave them out.
const DESCRIPTIVE: &[&str] = &[
    "red", "green", "blue", "yellow", "gray", "white", "black", "orange", "purple", "pink",
    "brown", "silver", "gold", "golden", "cyan", "magenta", "small", "large", "big", "little",
    "tiny", "tall", "short", "round", "square", "wooden", "metal", "plastic", "dark", "light",
    "empty",
];

/// Words after which a subgoal sentence's moved object has been named ("the fork *is*
/// left of the plate").
const VERBS: &[&str] = &[
    "is", "are", "remain", "remains", "sit", "sits", "lie", "lies", "stand", "stands", "rest",
    "rests", "has", "have", "was", "were", "be",
];

/// How a name matched a label.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelMatch {
    /// The label matched.
    pub label: String,
    /// The words of the text that matched it.
    pub found: String,
    /// Similarity in (0, 1]; 1 for an exact match after normalisation.
    pub similarity: f64,
}

impl LabelMatch {
    /// Whether the match was fuzzy (worth a warning).
    pub fn is_fuzzy(&self) -> bool {
        self.similarity < 1.0
    }
}

/// The objects a subgoal sentence mentions, in order of appearance: the first is the
/// target, the rest are references.
#[derive(Debug, Clone, PartialEq)]
pub struct SubgoalObjects {
    pub target: String,
    pub references: Vec<String>,
    /// Every match made, fuzzy ones included (for warnings).
    pub matches: Vec<LabelMatch>,
}

/// The plan's labels, normalised once.
#[derive(Debug, Clone)]
pub struct LabelMatcher {
    labels: Vec<(String, Vec<String>)>,
}

impl LabelMatcher {
    /// A matcher over `labels`, the exact strings the frames carry.
    pub fn new<S: AsRef<str>>(labels: impl IntoIterator<Item = S>) -> Self {
        let labels = labels
            .into_iter()
            .map(|label| {
                let label = label.as_ref().to_owned();
                let words = normalise(&label);
                (label, words)
            })
            .filter(|(_, words)| !words.is_empty())
            .collect();
        Self { labels }
    }

    /// The labels, as given.
    pub fn labels(&self) -> impl Iterator<Item = &str> {
        self.labels.iter().map(|(label, _)| label.as_str())
    }

    /// The labels joined for an error message.
    pub fn label_list(&self) -> String {
        self.labels
            .iter()
            .map(|(label, _)| format!("{label:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The label an object name denotes: the whole name against each label, else by
    /// its head noun.
    pub fn match_name(&self, name: &str) -> Option<LabelMatch> {
        let words = normalise(name);
        if words.is_empty() {
            return None;
        }
        let joined = words.join(" ");
        self.labels
            .iter()
            .map(|(label, label_words)| LabelMatch {
                label: label.clone(),
                found: name.trim().to_owned(),
                similarity: strsim::normalized_levenshtein(&joined, &label_words.join(" ")),
            })
            .filter(|found| found.similarity >= FUZZY_THRESHOLD)
            .max_by(|a, b| a.similarity.total_cmp(&b.similarity))
            .or_else(|| self.match_head_noun(name, &words))
    }

    /// A name and a label with the same head noun: the label's words all in the name
    /// ("round green bowl" is the "green bowl", "silver fork" the "fork"), the most
    /// specific such label winning; or the name's words all in one label alone, the
    /// rest of it descriptive ("bowl" is the "green bowl" when there is no other bowl).
    fn match_head_noun(&self, name: &str, words: &[String]) -> Option<LabelMatch> {
        let head = words.last()?;
        let same_head = || {
            self.labels
                .iter()
                .filter(move |(_, label_words)| label_words.last() == Some(head))
        };
        let found = |label: &str| {
            Some(LabelMatch {
                label: label.to_owned(),
                found: name.trim().to_owned(),
                similarity: HEAD_NOUN_SIMILARITY,
            })
        };
        let within_name: Vec<&(String, Vec<String>)> = same_head()
            .filter(|(_, label_words)| label_words.iter().all(|w| words.contains(w)))
            .collect();
        if let Some(most) = within_name.iter().map(|(_, w)| w.len()).max() {
            let mut best = within_name.iter().filter(|(_, w)| w.len() == most);
            return match (best.next(), best.next()) {
                (Some((label, _)), None) => found(label),
                _ => None,
            };
        }
        // Else the same words but for descriptive ones, with no colour of the name's
        // contradicting the label's ("small cube" is the "red cube", "blue bowl" is not
        // the "green bowl").
        let core = |w: &[String]| -> Vec<String> {
            w.iter()
                .filter(|w| !DESCRIPTIVE.contains(&w.as_str()))
                .cloned()
                .collect()
        };
        let colours = |w: &[String]| -> Vec<String> {
            w.iter()
                .filter(|w| COLOURS.contains(&w.as_str()))
                .cloned()
                .collect()
        };
        let (name_core, name_colours) = (core(words), colours(words));
        let mut within_label = same_head().filter(|(_, label_words)| {
            let label_colours = colours(label_words);
            core(label_words) == name_core
                && (label_colours.is_empty()
                    || name_colours.iter().all(|c| label_colours.contains(c)))
        });
        match (within_label.next(), within_label.next()) {
            (Some((label, _)), None) => found(label),
            _ => None,
        }
    }

    /// The labels a sentence mentions. Exact mentions win; among overlapping candidate
    /// spans the longer label and then the closer match is kept. `None` when it names
    /// no label, or when its moved object (what comes before the verb) is none.
    pub fn match_sentence(&self, text: &str) -> Option<SubgoalObjects> {
        let words = normalise(text);
        // Candidates: (start word, word count, match).
        let mut candidates: Vec<(usize, usize, LabelMatch)> = Vec::new();
        for (label, label_words) in &self.labels {
            let n = label_words.len();
            if n > words.len() {
                continue;
            }
            let wanted = label_words.join(" ");
            for start in 0..=words.len() - n {
                let window = words[start..start + n].join(" ");
                let similarity = if window == wanted {
                    1.0
                } else {
                    strsim::normalized_levenshtein(&window, &wanted)
                };
                if similarity >= FUZZY_THRESHOLD {
                    candidates.push((
                        start,
                        n,
                        LabelMatch {
                            label: label.clone(),
                            found: window,
                            similarity,
                        },
                    ));
                }
            }
        }
        candidates.sort_by(|a, b| {
            b.2.similarity
                .total_cmp(&a.2.similarity)
                .then(b.1.cmp(&a.1))
                .then(a.0.cmp(&b.0))
        });
        let mut used = vec![false; words.len()];
        let mut chosen: Vec<(usize, LabelMatch)> = Vec::new();
        for (start, n, found) in candidates {
            if used[start..start + n].iter().any(|taken| *taken) {
                continue;
            }
            used[start..start + n]
                .iter_mut()
                .for_each(|taken| *taken = true);
            chosen.push((start, found));
        }
        chosen.sort_by_key(|(start, _)| *start);
        // The moved object comes before the verb; a sentence whose first known object
        // comes after it has a subject that is no plan object, and its reference must
        // not become the target ("the fork is left of the plate" without a fork).
        let verb = words.iter().position(|w| VERBS.contains(&w.as_str()));
        if let (Some(verb), Some((first, _))) = (verb, chosen.first())
            && *first > verb
            && verb > 0
        {
            return None;
        }
        let mut labels: Vec<String> = Vec::new();
        let mut matches = Vec::new();
        for (_, found) in chosen {
            if !labels.contains(&found.label) {
                labels.push(found.label.clone());
            }
            matches.push(found);
        }
        let mut labels = labels.into_iter();
        let target = labels.next()?;
        Some(SubgoalObjects {
            target,
            references: labels.collect(),
            matches,
        })
    }
}

/// Lowercase words without articles, plurals folded, "block" read as "cube", "grey" as
/// "gray" (CLIPort's spelling).
pub fn normalise(text: &str) -> Vec<String> {
    text.to_lowercase()
        .split(|c: char| !c.is_alphanumeric())
        .filter(|word| !word.is_empty() && !matches!(*word, "a" | "an" | "the"))
        .map(|word| {
            let word = match word {
                "block" | "blocks" | "cubes" => "cube",
                "grey" => "gray",
                other => other,
            };
            singular(word).to_owned()
        })
        .collect()
}

fn singular(word: &str) -> &str {
    if word.len() > 3 && word.ends_with('s') && !word.ends_with("ss") && !word.ends_with("us") {
        &word[..word.len() - 1]
    } else {
        word
    }
}

/// An object name as a label: normalised words joined ("A Red Block" -> "red cube").
pub fn label_from_name(name: &str) -> String {
    normalise(name).join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matcher() -> LabelMatcher {
        LabelMatcher::new([
            "red cube",
            "green cube",
            "red bowl",
            "green bowl",
            "gray tray",
            "drawer",
        ])
    }

    #[test]
    fn sentence_target_then_references() {
        let found = matcher()
            .match_sentence("The red cube is inside the red bowl.")
            .unwrap();
        assert_eq!(found.target, "red cube");
        assert_eq!(found.references, vec!["red bowl".to_owned()]);
        assert!(found.matches.iter().all(|found| !found.is_fuzzy()));
    }

    #[test]
    fn synonyms_and_plurals_are_exact() {
        let found = matcher()
            .match_sentence("The Green Block remains on the grey trays")
            .unwrap();
        assert_eq!(found.target, "green cube");
        assert_eq!(found.references, vec!["gray tray".to_owned()]);
        assert!(found.matches.iter().all(|found| !found.is_fuzzy()));
    }

    #[test]
    fn fuzzy_match_is_marked() {
        let found = matcher()
            .match_sentence("The red cub is inside the red bowl.")
            .unwrap();
        assert_eq!(found.target, "red cube");
        assert!(found.matches[0].is_fuzzy());
        assert!(!found.matches[1].is_fuzzy());
    }

    #[test]
    fn single_word_label_and_no_match() {
        let found = matcher().match_sentence("The drawer is open.").unwrap();
        assert_eq!(found.target, "drawer");
        assert!(found.references.is_empty());
        assert!(
            matcher()
                .match_sentence("The apple is on the plate.")
                .is_none()
        );
    }

    #[test]
    fn names_with_extra_or_missing_descriptions_match_by_head_noun() {
        let m = LabelMatcher::new(["green bowl", "red bowl", "plate", "fork", "red cube"]);
        let label = |name: &str| m.match_name(name).map(|found| found.label);
        assert_eq!(label("round green bowl").as_deref(), Some("green bowl"));
        assert_eq!(label("white plate").as_deref(), Some("plate"));
        assert_eq!(label("the silver fork").as_deref(), Some("fork"));
        assert!(m.match_name("white plate").unwrap().is_fuzzy());
        // Two bowls: "bowl" alone is ambiguous; "cube" is the only cube.
        assert_eq!(label("bowl"), None);
        assert_eq!(label("small cube").as_deref(), Some("red cube"));
        // Another colour is another object, and another noun another thing.
        assert_eq!(label("blue bowl"), None);
        assert_eq!(label("green cup"), None);
    }

    #[test]
    fn a_reference_never_becomes_the_target() {
        let m = LabelMatcher::new(["plate", "red cube"]);
        assert!(m.match_sentence("The fork is left of the plate.").is_none());
        let found = m
            .match_sentence("The red cube is left of the plate.")
            .unwrap();
        assert_eq!(found.target, "red cube");
        assert_eq!(found.references, ["plate"]);
    }

    #[test]
    fn names_to_labels() {
        let m = matcher();
        assert_eq!(m.match_name("a red block").unwrap().label, "red cube");
        assert!(!m.match_name("a red block").unwrap().is_fuzzy());
        assert_eq!(m.match_name("Grey tray").unwrap().label, "gray tray");
        assert!(m.match_name("a blue plate").is_none());
        assert_eq!(label_from_name("A Yellow Block"), "yellow cube");
    }
}
