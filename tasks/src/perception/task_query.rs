//! A task as the text encoder is asked it: the object of the request, in one canonical form.
//!
//! Users word a task many ways: "Where can I cross the river?", "search the park for a
//! bench", "is there a blue car around here?". A sentence encoder embeds the whole sentence,
//! so a question's or a long request's scaffolding (where, search, the park) pulls the
//! embedding away from what is sought, and the relevancy's negatives and temperature were
//! calibrated on requests of the form "find {object}". So the request is cut to its object
//! and asked again as "find {object}"; a task already in that form is unchanged. Whether
//! that pays depends on the encoder: with MiniLM it does not ([`TaskForm`]), so it is an
//! option, not the default.
//!
//! The rules are about English requests only: nothing here knows what a world contains.

use super::text::{TextEncoder, l2_normalize};
use crate::Error;

/// Which text of a task is embedded.
///
/// Measured on `config/missions/paraphrases.toml` (HALO and Gain, 6 seeds x 2 starts, 960
/// task runs): the words as given score a CR 0.014 higher than the ensemble (95 % interval
/// 0.001 to 0.027), though the ensemble's goal cells are the more relevant (caption-level
/// relevancy 0.725 against 0.704, canonical 0.695). So the default is the words as given; the
/// other forms stay for encoders trained on templated prompts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskForm {
    /// The mean of the embeddings of the words as given and of their canonical form
    /// ([`task_query`]): the canonical form strips a question's or a request's scaffolding,
    /// the words as given keep the context a long request names ("a house built near the
    /// water" on "the shore of the lake"). A task already canonical is embedded once.
    Ensemble,
    /// Only "find {object}", the request's object cut out of its phrasing.
    Canonical,
    /// Only the words as given.
    #[default]
    Verbatim,
}

impl TaskForm {
    /// The texts whose mean embedding stands for `task` (one or two, never the same twice).
    pub fn queries(self, task: &str) -> Vec<String> {
        match self {
            Self::Ensemble => {
                let canonical = task_query(task);
                if canonical == task {
                    vec![canonical]
                } else {
                    vec![task.to_owned(), canonical]
                }
            }
            Self::Canonical => vec![task_query(task)],
            Self::Verbatim => vec![task.to_owned()],
        }
    }

    /// The unit embedding that stands for `task`: the encoder's own when there is one query,
    /// bit for bit, else the normalised mean.
    pub fn embed(self, encoder: &dyn TextEncoder, task: &str) -> Result<Vec<f32>, Error> {
        let queries = self.queries(task);
        let texts: Vec<&str> = queries.iter().map(String::as_str).collect();
        let mut embeddings = encoder.embed_all(&texts)?;
        if embeddings.len() == 1 {
            return Ok(embeddings.remove(0));
        }
        let mut mean = vec![0.0f32; encoder.dim()];
        for embedding in &embeddings {
            if embedding.len() != mean.len() {
                return Err(Error::Inference {
                    model: encoder.model_id().to_owned(),
                    reason: format!(
                        "{} values for {task:?}, its dimension is {}",
                        embedding.len(),
                        mean.len()
                    ),
                });
            }
            mean.iter_mut().zip(embedding).for_each(|(m, x)| *m += x);
        }
        l2_normalize(&mut mean);
        Ok(mean)
    }
}

/// `task` as "find {object}": lower case, punctuation and politeness dropped, the object of
/// its request verb ("locate X", "search P for X"), question ("where is X", "is there X",
/// "where can I V" as "somewhere to V") or need ("I need X") kept, with trailing fillers
/// ("around here", "please") and a vague "somewhere" before a place removed. Text with no
/// recognisable request is taken as the object itself.
pub fn task_query(task: &str) -> String {
    let words = words_of(task);
    let object = object_of(&words);
    if object.is_empty() {
        return format!("find {}", words.join(" ")).trim_end().to_owned();
    }
    format!("find {}", object.join(" "))
}

/// Phrases that ask for what follows them.
const REQUESTS: &[&[&str]] = &[
    &["find", "me"],
    &["find"],
    &["locate"],
    &["look", "for"],
    &["looking", "for"],
    &["search", "for"],
    &["searching", "for"],
    &["hunt", "for"],
    &["scout", "for"],
    &["check", "for"],
    &["seek"],
    &["spot"],
    &["identify"],
    &["show", "me"],
    &["take", "me", "to"],
    &["get", "me", "to"],
    &["bring", "me", "to"],
    &["guide", "me", "to"],
    &["fly", "to"],
    &["go", "to"],
    &["head", "to"],
    &["navigate", "to"],
];

/// Verbs of a sweep over a place, whose object follows a later "for" ("search P for X").
const SEARCHES: &[&str] = &[
    "search", "scan", "explore", "check", "sweep", "comb", "survey", "look", "fly", "follow", "go",
    "head", "patrol",
];

/// Openings that carry no request: dropped from the front, repeatedly.
const POLITENESS: &[&[&str]] = &[
    &["please"],
    &["hey"],
    &["ok"],
    &["okay"],
    &["now"],
    &["drone"],
    &["can", "you"],
    &["could", "you"],
    &["would", "you"],
    &["will", "you"],
    &["i", "want", "you", "to"],
    &["i", "would", "like", "you", "to"],
    &["help", "me"],
    &["try", "to"],
    &["let", "us"],
    &["go", "and"],
    &["then"],
    &["and"],
];

/// Endings that say nothing about the object: dropped from the back, repeatedly.
const FILLERS: &[&[&str]] = &[
    &["please"],
    &["for", "me"],
    &["for", "us"],
    &["anywhere"],
    &["somewhere"],
    &["around", "here"],
    &["near", "here"],
    &["nearby"],
    &["in", "the", "area"],
    &["in", "this", "area"],
    &["here"],
    &["now"],
];

const AUXILIARIES: &[&str] = &[
    "can", "could", "should", "do", "might", "would", "will", "may",
];
const SUBJECTS: &[&str] = &["i", "we", "you", "one", "people", "someone", "they"];

fn words_of(text: &str) -> Vec<String> {
    let lower = text.to_lowercase();
    let mut words = Vec::new();
    for raw in lower.split(|c: char| !(c.is_alphanumeric() || c == '\'' || c == '-')) {
        let word = raw.trim_matches(|c| c == '\'' || c == '-');
        if word.is_empty() {
            continue;
        }
        match word {
            "where's" => words.extend(["where", "is"].map(str::to_owned)),
            "what's" => words.extend(["what", "is"].map(str::to_owned)),
            "there's" => words.extend(["there", "is"].map(str::to_owned)),
            "i'm" => words.extend(["i", "am"].map(str::to_owned)),
            "we're" => words.extend(["we", "are"].map(str::to_owned)),
            "i'd" => words.extend(["i", "would"].map(str::to_owned)),
            "we'd" => words.extend(["we", "would"].map(str::to_owned)),
            "let's" => words.extend(["let", "us"].map(str::to_owned)),
            _ => words.push(word.to_owned()),
        }
    }
    words
}

fn starts_with(words: &[String], phrase: &[&str]) -> bool {
    words.len() >= phrase.len() && words.iter().zip(phrase).all(|(w, p)| w == p)
}

fn one_of(word: Option<&String>, set: &[&str]) -> bool {
    word.is_some_and(|w| set.contains(&w.as_str()))
}

fn object_of(words: &[String]) -> Vec<String> {
    let words = drop_politeness(words);
    if let Some(object) = question_object(words).or_else(|| need_object(words)) {
        return object;
    }
    for start in 0..words.len() {
        let rest = &words[start..];
        if let Some(phrase) = REQUESTS.iter().find(|p| starts_with(rest, p)) {
            return tidy(&rest[phrase.len()..]);
        }
        if one_of(rest.first(), SEARCHES)
            && let Some(at) = rest.iter().position(|w| w == "for")
        {
            return object_of_rest(&rest[at + 1..]);
        }
    }
    tidy(words)
}

/// The object after a request: itself a request ("where can I find X") or the object.
fn object_of_rest(rest: &[String]) -> Vec<String> {
    let rest = drop_politeness(rest);
    if REQUESTS.iter().any(|p| starts_with(rest, p)) {
        return object_of(rest);
    }
    tidy(rest)
}

/// "where is X", "is there X", "has there been X", "do you see X", "where can I V",
/// "how can we V", "what is X".
fn question_object(words: &[String]) -> Option<Vec<String>> {
    let first = words.first()?.as_str();
    let rest = &words[1..];
    let after_there = |rest: &[String]| -> Vec<String> {
        let rest = if starts_with(rest, &["there"]) {
            &rest[1..]
        } else {
            rest
        };
        object_of_rest(rest)
    };
    match first {
        "where" | "what" | "which" if one_of(rest.first(), &["is", "are", "was"]) => {
            Some(after_there(&rest[1..]))
        }
        "where" | "how" if one_of(rest.first(), AUXILIARIES) && one_of(rest.get(1), SUBJECTS) => {
            Some(somewhere_to(&rest[2..]))
        }
        "is" | "are" if starts_with(rest, &["there"]) => Some(object_of_rest(&rest[1..])),
        "has" | "have" if starts_with(rest, &["there", "been"]) => Some(object_of_rest(&rest[2..])),
        "do" | "can" | "could" | "did"
            if one_of(rest.first(), SUBJECTS)
                && one_of(rest.get(1), &["see", "spot", "find", "locate"]) =>
        {
            Some(object_of_rest(&rest[2..]))
        }
        _ => None,
    }
}

/// "I need X", "we want to V" (as "somewhere to V"), "I am looking for X".
fn need_object(words: &[String]) -> Option<Vec<String>> {
    if !one_of(words.first(), SUBJECTS) {
        return None;
    }
    let mut rest = &words[1..];
    if one_of(rest.first(), &["would", "am", "are"]) {
        rest = &rest[1..];
    }
    if !one_of(rest.first(), &["need", "want", "like", "needs", "wants"]) {
        return None;
    }
    let rest = &rest[1..];
    Some(if starts_with(rest, &["to"]) {
        somewhere_to(&rest[1..])
    } else {
        object_of_rest(rest)
    })
}

/// The verb phrase of "where can I V" as "somewhere to V", unless V is itself a request.
fn somewhere_to(verb_phrase: &[String]) -> Vec<String> {
    if REQUESTS.iter().any(|p| starts_with(verb_phrase, p)) {
        return object_of(verb_phrase);
    }
    let verb_phrase = tidy(verb_phrase);
    if verb_phrase.is_empty() {
        return verb_phrase;
    }
    let mut out = vec!["somewhere".to_owned(), "to".to_owned()];
    out.extend(verb_phrase);
    out
}

fn drop_politeness(mut words: &[String]) -> &[String] {
    while let Some(phrase) = POLITENESS
        .iter()
        .find(|p| starts_with(words, p) && words.len() > p.len())
    {
        words = &words[phrase.len()..];
    }
    words
}

/// Trailing fillers off; a vague "somewhere" or "anywhere" before a place dropped ("a house
/// somewhere along the trail"), kept where it is the object ("somewhere to sit").
fn tidy(words: &[String]) -> Vec<String> {
    let mut words = drop_politeness(words);
    while let Some(phrase) = FILLERS.iter().find(|p| {
        words.len() > p.len()
            && words[words.len() - p.len()..]
                .iter()
                .zip(p.iter())
                .all(|(w, f)| w == f)
    }) {
        words = &words[..words.len() - phrase.len()];
    }
    let mut out: Vec<String> = Vec::with_capacity(words.len());
    for (i, word) in words.iter().enumerate() {
        let vague = word == "somewhere" || word == "anywhere";
        let names_a_place = words
            .get(i + 1)
            .is_some_and(|next| next != "to" && next != "where");
        if vague && i > 0 && names_a_place {
            continue;
        }
        out.push(word.clone());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_task_in_the_canonical_form_is_unchanged() {
        for task in [
            "find a blue car",
            "find somewhere to have a picnic",
            "find a car accident",
            "find the football stadium",
            "find a house along the trail",
            "find somewhere to cross the river",
            "find a house near the lake",
        ] {
            assert_eq!(task_query(task), task);
        }
    }

    #[test]
    fn questions_become_requests_for_their_object() {
        let cases = [
            (
                "Is there a blue car anywhere around here?",
                "find a blue car",
            ),
            (
                "Where could we have a picnic?",
                "find somewhere to have a picnic",
            ),
            ("Where's the football stadium?", "find the football stadium"),
            ("Where is there a bench?", "find a bench"),
            ("Has there been a car crash somewhere?", "find a car crash"),
            (
                "Is there a house somewhere along the trail?",
                "find a house along the trail",
            ),
            (
                "How can I get across the river?",
                "find somewhere to get across the river",
            ),
            ("Where can I find a bench?", "find a bench"),
            ("Do you see a red truck?", "find a red truck"),
        ];
        for (task, query) in cases {
            assert_eq!(task_query(task), query, "{task}");
        }
    }

    #[test]
    fn a_sweep_over_a_place_asks_for_what_it_sweeps_for() {
        let cases = [
            (
                "search the streets near the school for a car that is painted red",
                "find a car that is painted red",
            ),
            (
                "fly over the town and look for the big water tower",
                "find the big water tower",
            ),
            ("look for a yellow tent please", "find a yellow tent"),
            ("please locate the helipad", "find the helipad"),
            ("Can you find me a parking lot?", "find a parking lot"),
        ];
        for (task, query) in cases {
            assert_eq!(task_query(task), query, "{task}");
        }
    }

    #[test]
    fn needs_become_requests() {
        assert_eq!(
            task_query("I need somewhere to land"),
            "find somewhere to land"
        );
        assert_eq!(task_query("we want to rest"), "find somewhere to rest");
        assert_eq!(
            task_query("I'm looking for a gas station"),
            "find a gas station"
        );
    }

    #[test]
    fn text_without_a_request_is_the_object() {
        assert_eq!(task_query("red roof"), "find red roof");
        assert_eq!(task_query("  "), "find");
        assert_eq!(task_query("somewhere to sit"), "find somewhere to sit");
    }

    #[test]
    fn each_form_embeds_its_queries() {
        assert_eq!(TaskForm::Verbatim.queries("Where is X?"), ["Where is X?"]);
        assert_eq!(TaskForm::Canonical.queries("Where is X?"), ["find x"]);
        assert_eq!(
            TaskForm::Ensemble.queries("Where is X?"),
            ["Where is X?", "find x"]
        );
        assert_eq!(TaskForm::Ensemble.queries("find x"), ["find x"]);
    }

    /// Embeds each text as a one-hot on a hash of it, so a mean is visible.
    struct OneHot;

    impl TextEncoder for OneHot {
        fn dim(&self) -> usize {
            8
        }
        fn model_id(&self) -> &str {
            "one-hot"
        }
        fn embed(&self, text: &str) -> Result<Vec<f32>, Error> {
            let mut v = vec![0.0; 8];
            v[text.len() % 8] = 1.0;
            Ok(v)
        }
    }

    #[test]
    fn the_ensemble_is_the_normalised_mean_and_a_canonical_task_its_own_embedding() {
        let mean = TaskForm::Ensemble
            .embed(&OneHot, "Where is X?")
            .unwrap_or_default();
        let half = std::f32::consts::FRAC_1_SQRT_2;
        // "Where is X?" has 11 characters, "find x" 6.
        let mut expected = vec![0.0; 8];
        expected[3] = half;
        expected[6] = half;
        assert_eq!(mean, expected);
        let own = TaskForm::Ensemble
            .embed(&OneHot, "find x")
            .unwrap_or_default();
        assert_eq!(own, OneHot.embed("find x").unwrap_or_default());
    }

    /// An encoder that gives one text fewer values than its dimension.
    struct Short;

    impl TextEncoder for Short {
        fn dim(&self) -> usize {
            8
        }
        fn model_id(&self) -> &str {
            "short"
        }
        fn embed(&self, text: &str) -> Result<Vec<f32>, Error> {
            Ok(vec![1.0; if text.starts_with("find") { 7 } else { 8 }])
        }
    }

    #[test]
    fn an_embedding_of_the_wrong_size_is_an_error_naming_the_model() {
        match TaskForm::Ensemble.embed(&Short, "Where is X?") {
            Err(Error::Inference { model, reason }) => {
                assert_eq!(model, "short");
                assert!(reason.contains("7 values"), "{reason}");
                assert!(reason.contains("dimension is 8"), "{reason}");
            }
            other => panic!("expected an inference error, got {other:?}"),
        }
    }
}
