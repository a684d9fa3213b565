//! Compound words the text encoder has no token for, written as the two words it has.
//!
//! A user asks for "a house on the lakeshore" or "a footbridge". MiniLM's WordPiece
//! vocabulary has "lake", "shore", "foot" and "bridge" but neither compound, so it cuts them
//! into sub-word pieces ("lakes", "##hore") whose embedding is far from the lake. Measured on
//! the held-out paraphrases (seeds 6-17), forest-hard's lakeside house asked as "house on
//! the lakeshore" scored CR 0.48, against 0.78-0.90 for the phrasings that name "the lake" as
//! a word: a relevancy that does not light the lake up loses the house's context.
//!
//! The rule knows English, not the world: a word the encoder lacks is split where both sides
//! are words it has, each at least [`MIN_PART`] letters, and never where the right side is an
//! inflection after a doubled or bridging consonant ("picnicking" is not "picnic king").

/// The shortest side of a split: "un" + "able" and the like are prefixes, not words.
const MIN_PART: usize = 3;

/// Endings that, after one consonant, make an inflection rather than a second word.
const INFLECTIONS: &[&str] = &["ing", "ings", "ed", "er", "ers", "es"];

/// `text` with every word `knows` rejects, and that is two words it accepts, written as
/// those two words. Everything else (case, spacing, punctuation) is kept as given. `knows`
/// is asked lower-case ASCII words only; other words are left alone.
pub fn split_compounds(text: &str, knows: impl Fn(&str) -> bool) -> String {
    let mut out = String::with_capacity(text.len() + 4);
    let mut word_start = None;
    for (i, c) in text.char_indices().chain([(text.len(), ' ')]) {
        match (word_start, c.is_alphabetic()) {
            (None, true) => word_start = Some(i),
            (Some(start), false) => {
                push_word(&mut out, &text[start..i], &knows);
                word_start = None;
            }
            _ => {}
        }
        if word_start.is_none() && i < text.len() {
            out.push(c);
        }
    }
    out
}

fn push_word(out: &mut String, word: &str, knows: &impl Fn(&str) -> bool) {
    match word
        .is_ascii()
        .then(|| compound_split(word, knows))
        .flatten()
    {
        Some(at) => {
            out.push_str(&word[..at]);
            out.push(' ');
            out.push_str(&word[at..]);
        }
        None => out.push_str(word),
    }
}

/// Where `word` splits into two known words (`None`: it is known, or no split is). Of
/// several splits the most even one is taken: it leaves the least to chance in either side.
fn compound_split(word: &str, knows: &impl Fn(&str) -> bool) -> Option<usize> {
    let lower = word.to_ascii_lowercase();
    if lower.len() < 2 * MIN_PART || knows(&lower) {
        return None;
    }
    (MIN_PART..=lower.len() - MIN_PART)
        .filter(|&at| {
            let (left, right) = lower.split_at(at);
            !INFLECTIONS.contains(&&right[1..]) && knows(left) && knows(right)
        })
        .min_by_key(|&at| (lower.len() - 2 * at.min(lower.len() - at), at))
}

#[cfg(test)]
mod tests {
    use super::*;

    const WORDS: &[&str] = &[
        "house", "on", "the", "lake", "lakes", "shore", "foot", "bridge", "find", "a", "picnic",
        "king", "river", "bed", "car", "park", "able",
    ];

    fn knows(word: &str) -> bool {
        WORDS.contains(&word)
    }

    #[test]
    fn a_compound_the_vocabulary_lacks_is_written_as_its_two_words() {
        assert_eq!(
            split_compounds("house on the lakeshore", knows),
            "house on the lake shore"
        );
        assert_eq!(
            split_compounds("find a footbridge", knows),
            "find a foot bridge"
        );
    }

    #[test]
    fn known_words_case_and_punctuation_are_kept() {
        assert_eq!(
            split_compounds("Is there a Footbridge, near the LAKE?", knows),
            "Is there a Foot bridge, near the LAKE?"
        );
        assert_eq!(split_compounds("  find  a car  ", knows), "  find  a car  ");
        assert_eq!(split_compounds("", knows), "");
    }

    #[test]
    fn inflections_prefixes_and_unknown_words_are_not_split() {
        // picnic + king and river + bed are both pairs of words, but an inflection after a
        // consonant ("picnick-ing", "riverb-ed") is the likelier reading; "unable" has a
        // two-letter side; "xyzzyplugh" has no known side at all.
        for word in [
            "picnicking",
            "riverbed",
            "unable",
            "xyzzyplugh",
            "lakeshore?",
        ] {
            let split = split_compounds(word, knows);
            if word == "lakeshore?" {
                assert_eq!(split, "lake shore?");
            } else {
                assert_eq!(split, word);
            }
        }
    }

    #[test]
    fn of_several_splits_the_most_even_is_taken() {
        let knows = |w: &str| ["abc", "defgh", "abcd", "efgh"].contains(&w);
        assert_eq!(split_compounds("abcdefgh", knows), "abcd efgh");
    }

    #[test]
    fn words_beyond_ascii_are_left_to_the_encoder() {
        assert_eq!(split_compounds("café lakeshore", knows), "café lake shore");
        assert_eq!(split_compounds("lakeshoreé", knows), "lakeshoreé");
    }
}
