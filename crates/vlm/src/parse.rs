//! Readers for VLM answers, which arrive in many shapes: JSON with markdown fences or
//! prose around it, Python-style lists, numbered lists inline or one per line, "Yes." /
//! "**No**" / "No, because ...", code with or without fences.

/// An answer did not have the expected shape.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("expected {expected}: {reason}")]
pub struct ParseError {
    /// What was asked for, e.g. "a JSON list of strings".
    pub expected: &'static str,
    /// What was wrong.
    pub reason: String,
}

impl ParseError {
    fn new(expected: &'static str, reason: impl Into<String>) -> Self {
        Self {
            expected,
            reason: reason.into(),
        }
    }
}

const STRING_LIST: &str = "a JSON list of strings";
const NUMBERED_LIST: &str = "a numbered list";
const YES_NO: &str = "Yes or No";
const CODE: &str = "a code block";

/// A list of strings: `["a red cube", "a gray tray"]`, possibly fenced, with prose
/// around it, single-quoted or with typographic quotes; failing that, a bulleted or
/// numbered list of names. `[]` is an empty list.
pub fn string_list(answer: &str) -> Result<Vec<String>, ParseError> {
    let text = normalise_quotes(answer);
    for (start, _) in text.match_indices('[') {
        let Some(end) = matching_bracket(&text, start) else {
            continue;
        };
        let slice = &text[start..=end];
        if let Ok(items) = serde_json::from_str::<Vec<String>>(slice) {
            return Ok(clean_items(items));
        }
        if let Some(items) = quoted_items(&slice[1..slice.len() - 1]) {
            return Ok(clean_items(items));
        }
    }
    let items: Vec<String> = text
        .lines()
        .filter_map(list_item)
        .map(strip_markdown)
        .filter(|item| !item.is_empty())
        .collect();
    if items.is_empty() {
        Err(ParseError::new(
            STRING_LIST,
            "no [...] list and no list items found",
        ))
    } else {
        Ok(clean_items(items))
    }
}

/// The items of a numbered list, `1. ...`, `2) ...`, `**3.** ...`, `Sub-goal 4: ...`,
/// one per line or inline after a heading ("Sub-Goals: 1. ... 2. ..."). Numbering must
/// start at 1 and count up; an item ends at the next number or at the end of its line.
pub fn numbered_list(answer: &str) -> Result<Vec<String>, ParseError> {
    let text = answer.replace("**", "").replace("__", "");
    let mut items = Vec::new();
    for line in text.lines() {
        let mut rest = line;
        while let Some((marker_start, item_start)) = find_marker(rest, items.len() + 1) {
            if let Some(last) = items.last_mut().filter(|_| marker_start > 0) {
                // An inline marker: the text before it belongs to the previous item,
                // unless this line opened with the heading that precedes item 1.
                let before = rest[..marker_start].trim();
                if !before.is_empty() && !ends_heading(before) {
                    append(last, before);
                }
            }
            items.push(String::new());
            rest = &rest[item_start..];
            let end = find_marker(rest, items.len() + 1).map_or(rest.len(), |(start, _)| start);
            if let Some(last) = items.last_mut() {
                append(last, rest[..end].trim());
            }
            rest = &rest[end..];
        }
    }
    let items: Vec<String> = items
        .into_iter()
        .map(|item| strip_decoration(&item).to_owned())
        .filter(|item| !item.is_empty())
        .collect();
    if items.is_empty() {
        Err(ParseError::new(NUMBERED_LIST, "no line starts with \"1.\""))
    } else {
        Ok(items)
    }
}

/// A yes/no answer: the first word when it is yes or no ("Yes.", "**No**", "No,
/// because ..."), else "answer: X", else the only one of the two words that occurs.
pub fn yes_no(answer: &str) -> Result<bool, ParseError> {
    let lower = answer.to_lowercase();
    let words: Vec<&str> = lower
        .split(|c: char| !c.is_alphanumeric())
        .filter(|word| !word.is_empty())
        .collect();
    let verdict = |word: &str| match word {
        "yes" | "true" => Some(true),
        "no" | "false" => Some(false),
        _ => None,
    };
    if let Some(first) = words.first().and_then(|word| verdict(word)) {
        return Ok(first);
    }
    for (index, word) in words.iter().enumerate() {
        if *word == "answer" {
            let next = words[index + 1..]
                .iter()
                .find(|word| !matches!(**word, "is" | "the" | "final" | "my" | "would" | "be"));
            if let Some(found) = next.and_then(|word| verdict(word)) {
                return Ok(found);
            }
        }
    }
    let yes = words.contains(&"yes");
    let no = words.contains(&"no");
    match (yes, no) {
        (true, false) => Ok(true),
        (false, true) => Ok(false),
        (true, true) => Err(ParseError::new(YES_NO, "both yes and no occur")),
        (false, false) => Err(ParseError::new(YES_NO, "neither yes nor no occurs")),
    }
}

/// `count` yes/no answers, one per numbered line (a single answer may be unnumbered).
pub fn numbered_yes_no(answer: &str, count: usize) -> Result<Vec<bool>, ParseError> {
    let items = match numbered_list(answer) {
        Ok(items) => items,
        Err(_) if count == 1 => return yes_no(answer).map(|answer| vec![answer]),
        Err(err) => return Err(ParseError::new(YES_NO, err.reason)),
    };
    if items.len() != count {
        return Err(ParseError::new(
            YES_NO,
            format!("{} numbered answers for {count} subgoals", items.len()),
        ));
    }
    items.iter().map(|item| yes_no(item)).collect()
}

/// The code of an answer: the fenced blocks that define a function (all fenced blocks
/// when none does), else the text from the first `def` on. An unterminated fence (an
/// answer cut at the token limit) runs to the end.
pub fn code_block(answer: &str) -> Result<String, ParseError> {
    let mut blocks = Vec::new();
    let mut rest = answer;
    while let Some(open) = rest.find("```") {
        let after = &rest[open + 3..];
        // The info string ("python", "py") runs to the end of the fence line.
        let body_start = after.find('\n').map_or(after.len(), |index| index + 1);
        let body = &after[body_start..];
        match body.find("```") {
            Some(close) => {
                blocks.push(&body[..close]);
                rest = &body[close + 3..];
            }
            None => {
                blocks.push(body);
                rest = "";
            }
        }
    }
    let code = if blocks.is_empty() {
        let start = answer
            .lines()
            .scan(0usize, |offset, line| {
                let here = *offset;
                *offset += line.len() + 1;
                Some((here, line))
            })
            .find(|(_, line)| line.trim_start().starts_with("def "))
            .map(|(offset, _)| offset)
            .ok_or_else(|| ParseError::new(CODE, "no ``` fence and no `def` line"))?;
        answer[start..].to_owned()
    } else {
        let defining: Vec<&str> = blocks
            .iter()
            .copied()
            .filter(|block| block.contains("def "))
            .collect();
        let chosen = if defining.is_empty() {
            blocks
        } else {
            defining
        };
        chosen
            .iter()
            .map(|block| block.trim_matches('\n').trim_end())
            .collect::<Vec<_>>()
            .join("\n\n")
    };
    let code = only_definitions(&code);
    if code.trim().is_empty() {
        Err(ParseError::new(CODE, "the code block is empty"))
    } else {
        Ok(code)
    }
}

/// The function definitions of `code` and nothing else: models add prose, top-level
/// calls or an "# Example usage" section after the functions, which the language does
/// not allow. A top-level line inside an open bracket belongs to the statement before.
fn only_definitions(code: &str) -> String {
    if !code.lines().any(|line| line.starts_with("def ")) {
        // Nothing to keep apart: the compiler says what is missing.
        return code.trim_matches('\n').trim_end().to_owned();
    }
    let mut kept: Vec<&str> = Vec::new();
    let mut in_def = false;
    let mut depth = 0i32;
    for line in code.lines() {
        let top_level = !line.starts_with([' ', '\t']) && !line.trim().is_empty();
        if top_level && depth <= 0 {
            in_def = line.starts_with("def ");
            depth = 0;
        }
        if in_def {
            kept.push(line);
            depth += line
                .chars()
                .filter(|c| matches!(c, '(' | '[' | '{'))
                .count() as i32;
            depth -= line
                .chars()
                .filter(|c| matches!(c, ')' | ']' | '}'))
                .count() as i32;
        }
    }
    kept.join("\n").trim_matches('\n').trim_end().to_owned()
}

fn normalise_quotes(text: &str) -> String {
    text.replace(['\u{201c}', '\u{201d}', '\u{201e}'], "\"")
        .replace(['\u{2018}', '\u{2019}'], "'")
}

/// The index of the `]` closing the `[` at `start`, skipping brackets in strings.
fn matching_bracket(text: &str, start: usize) -> Option<usize> {
    let mut depth = 0usize;
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for (offset, c) in text[start..].char_indices() {
        if let Some(open) = quote {
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == open {
                quote = None;
            }
            continue;
        }
        match c {
            '"' | '\'' => quote = Some(c),
            '[' => depth += 1,
            ']' => {
                depth = depth.checked_sub(1)?;
                if depth == 0 {
                    return Some(start + offset);
                }
            }
            _ => {}
        }
    }
    None
}

/// Items of a Python-style list body: `'a', "b", 'c'` (a trailing comma allowed).
fn quoted_items(body: &str) -> Option<Vec<String>> {
    let mut items = Vec::new();
    let mut chars = body.trim().chars().peekable();
    loop {
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        let Some(open) = chars.next() else {
            return Some(items);
        };
        if open != '"' && open != '\'' {
            return None;
        }
        let mut item = String::new();
        loop {
            match chars.next()? {
                '\\' => item.push(chars.next()?),
                c if c == open => break,
                c => item.push(c),
            }
        }
        items.push(item);
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        match chars.next() {
            None => return Some(items),
            Some(',') => {}
            Some(_) => return None,
        }
    }
}

/// A bulleted or numbered line's text: `- red cube`, `* "red cube",`, `2. red cube`.
fn list_item(line: &str) -> Option<&str> {
    let line = line.trim();
    let rest = if let Some(rest) = line.strip_prefix(['-', '*', '\u{2022}']) {
        rest
    } else {
        let digits = line.len() - line.trim_start_matches(|c: char| c.is_ascii_digit()).len();
        if digits == 0 {
            return None;
        }
        line[digits..].strip_prefix(['.', ')'])?
    };
    let item = strip_decoration(rest);
    (!item.is_empty()).then_some(item)
}

fn strip_decoration(item: &str) -> &str {
    item.trim()
        .trim_end_matches(',')
        .trim()
        .trim_matches(|c| c == '"' || c == '\'' || c == '`')
        .trim()
}

/// A list item's name without Markdown emphasis or the commentary after it:
/// `**fork** – the object that must be moved` is `fork`.
fn strip_markdown(item: &str) -> String {
    let plain = item.replace("**", "").replace("__", "");
    let cut = [" – ", " — ", " - ", ": ", " (", " = "]
        .iter()
        .filter_map(|separator| plain.find(separator))
        .min()
        .unwrap_or(plain.len());
    let name = plain[..cut].trim().trim_end_matches(':');
    strip_decoration(name.trim_matches(|c| c == '*' || c == '_')).to_owned()
}

fn clean_items(items: Vec<String>) -> Vec<String> {
    items
        .into_iter()
        .map(|item| strip_decoration(&item).to_owned())
        .filter(|item| !item.is_empty())
        .collect()
}

/// Finds the marker of item `number` (`N.`, `N)` or `N:` followed by whitespace, at the
/// start of `text` or after whitespace): returns (marker start, item text start).
fn find_marker(text: &str, number: usize) -> Option<(usize, usize)> {
    let digits = number.to_string();
    let mut from = 0;
    while let Some(found) = text[from..].find(&digits) {
        let start = from + found;
        from = start + digits.len();
        let preceded_ok = text[..start]
            .chars()
            .next_back()
            .is_none_or(|c| c.is_whitespace() || c == '(' || c == '#');
        let after = &text[start + digits.len()..];
        let mut after_chars = after.chars();
        let punct_ok = matches!(after_chars.next(), Some('.' | ')' | ':'));
        let space_ok = after_chars.next().is_none_or(char::is_whitespace);
        if preceded_ok && punct_ok && space_ok {
            return Some((start, start + digits.len() + 1));
        }
    }
    None
}

/// Whether text before an inline "1." is a heading ("Sub-Goals:", "Sub-goal").
fn ends_heading(before: &str) -> bool {
    let lower = before.to_lowercase();
    lower.ends_with(':')
        || ["sub-goal", "subgoal", "step", "goal"]
            .iter()
            .any(|word| lower.ends_with(word))
}

fn append(item: &mut String, text: &str) {
    if text.is_empty() {
        return;
    }
    if !item.is_empty() {
        item.push(' ');
    }
    item.push_str(text);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(items: &[&str]) -> Vec<String> {
        items.iter().map(|item| (*item).to_owned()).collect()
    }

    #[test]
    fn string_lists_in_many_shapes() {
        let expected = strings(&["a red cube", "a gray tray", "a red bowl"]);
        let answers = [
            r#"["a red cube", "a gray tray", "a red bowl"]"#,
            "```json\n[\n    \"a red cube\",\n    \"a gray tray\",\n    \"a red bowl\"\n]\n```",
            "The task-related objects are:\n[\"a red cube\", \"a gray tray\", \"a red bowl\"]\nThe robot arm is ignored.",
            "['a red cube', 'a gray tray', 'a red bowl']",
            "[\u{201c}a red cube\u{201d}, \u{201c}a gray tray\u{201d}, \u{201c}a red bowl\u{201d}]",
            "[\"a red cube\", \"a gray tray\", \"a red bowl\",]",
            "- a red cube\n- a gray tray\n- a red bowl",
            "1. \"a red cube\"\n2. \"a gray tray\"\n3. \"a red bowl\"",
            "Objects [step 2]: [\"a red cube\", \"a gray tray\", \"a red bowl\"]",
        ];
        for answer in answers {
            assert_eq!(string_list(answer).unwrap(), expected, "{answer}");
        }
        let markdown = "Objects:\n- **fork** – the object that must be moved\n- __plate__: where it goes\n- *knife* (not needed)";
        assert_eq!(
            string_list(markdown).unwrap(),
            strings(&["fork", "plate", "knife"])
        );
    }

    #[test]
    fn string_list_edge_cases() {
        assert_eq!(string_list("[]").unwrap(), Vec::<String>::new());
        assert_eq!(
            string_list("Nothing is missing: []").unwrap(),
            Vec::<String>::new()
        );
        assert_eq!(
            string_list(r#"["the [left] bowl", "cube"]"#).unwrap(),
            strings(&["the [left] bowl", "cube"])
        );
        assert!(string_list("I see a red cube and a bowl.").is_err());
        assert!(string_list("").is_err());
    }

    #[test]
    fn numbered_lists() {
        let expected = strings(&[
            "The green cube is inside the green bowl.",
            "The red cube is inside the red bowl.",
            "The blue cube is on top of the gray tray.",
        ]);
        let answers = [
            "1. The green cube is inside the green bowl.\n2. The red cube is inside the red bowl.\n3. The blue cube is on top of the gray tray.",
            "Sub-Goals:\n1. The green cube is inside the green bowl.\n2. The red cube is inside the red bowl.\n3. The blue cube is on top of the gray tray.\n\nThese sub-goals complete the task.",
            "Sub-Goals: 1. The green cube is inside the green bowl.\n2. The red cube is inside the red bowl.\n3. The blue cube is on top of the gray tray.",
            "**1.** The green cube is inside the green bowl.\n**2.** The red cube is inside the red bowl.\n**3.** The blue cube is on top of the gray tray.",
            "1) The green cube is inside the green bowl.\n2) The red cube is inside the red bowl.\n3) The blue cube is on top of the gray tray.",
            "Sub-goal 1: The green cube is inside the green bowl.\nSub-goal 2: The red cube is inside the red bowl.\nSub-goal 3: The blue cube is on top of the gray tray.",
            "1. The green cube is inside the green bowl. 2. The red cube is inside the red bowl. 3. The blue cube is on top of the gray tray.",
            "   1.  The green cube is inside the green bowl.\n   2.  The red cube is inside the red bowl.\n   3.  The blue cube is on top of the gray tray.",
            "Here are the sub-goals:\n\n1. **The green cube is inside the green bowl.**\n2. **The red cube is inside the red bowl.**\n3. **The blue cube is on top of the gray tray.**",
        ];
        for answer in answers {
            assert_eq!(numbered_list(answer).unwrap(), expected, "{answer}");
        }
    }

    #[test]
    fn numbered_list_ignores_decimals_and_needs_items() {
        assert_eq!(
            numbered_list("1. Move the cube 0.5 m left of the bowl.\n2. Done").unwrap(),
            strings(&["Move the cube 0.5 m left of the bowl.", "Done"])
        );
        assert!(numbered_list("The red cube is inside the red bowl.").is_err());
        assert!(numbered_list("2. starts at two").is_err());
    }

    #[test]
    fn yes_no_answers() {
        let yes = [
            "Yes.",
            "yes",
            "YES",
            "**Yes**",
            "Yes, the red cube is already in the red bowl.",
            "Answer: Yes",
            "The answer is yes.",
            "Looking at the image, the blue cube sits on the gray tray. Yes.",
            "True",
        ];
        let no = [
            "No.",
            "no",
            "**No**",
            "No, because the red cube is still on the gray tray.",
            "No. The cube has not been moved.",
            "Answer: No.",
            "The red cube is on the tray, so the answer is no.",
            "The cube is not in the bowl: no.",
            "false",
        ];
        for answer in yes {
            assert!(yes_no(answer).unwrap(), "{answer}");
        }
        for answer in no {
            assert!(!yes_no(answer).unwrap(), "{answer}");
        }
        assert!(yes_no("I cannot tell from this image.").is_err());
        assert!(yes_no("Maybe yes, maybe no.").is_err());
        assert!(yes_no("").is_err());
    }

    #[test]
    fn batched_yes_no() {
        assert_eq!(
            numbered_yes_no("1. Yes\n2. No.\n3. **No**, it is not.", 3).unwrap(),
            vec![true, false, false]
        );
        assert_eq!(numbered_yes_no("Yes.", 1).unwrap(), vec![true]);
        assert!(numbered_yes_no("1. Yes\n2. No", 3).is_err());
        assert!(numbered_yes_no("1. Yes\n2. Unsure", 2).is_err());
    }

    #[test]
    fn code_blocks() {
        let program = "def satisfied(boxes):\n    bowl = boxes[\"red bowl\"]\n    return bowl";
        let answers = [
            format!("```python\n{program}\n```"),
            format!("Here is the program:\n\n```python\n{program}\n```\n\nIt returns the bowl."),
            format!("```\n{program}\n```"),
            format!("```py\n{program}\n"),
            program.to_owned(),
            format!("Sure! The region is the bowl.\n{program}"),
            format!("```text\nexplanation\n```\n```python\n{program}\n```"),
        ];
        for answer in &answers {
            assert_eq!(code_block(answer).unwrap(), program, "{answer}");
        }
        let two = "```python\ndef satisfied(boxes):\n    return workspace()\n```\nand\n```python\ndef unsatisfied(boxes):\n    return workspace()\n```";
        assert_eq!(
            code_block(two).unwrap(),
            "def satisfied(boxes):\n    return workspace()\n\ndef unsatisfied(boxes):\n    return workspace()"
        );
        let sloppy = format!(
            "```python\n{program}\n\n# Example usage\nboxes = {{\"red bowl\": (1, 2, 3, 4)}}\nprint(satisfied(boxes))\n```"
        );
        assert_eq!(code_block(&sloppy).unwrap(), program);
        let wrapped =
            "def satisfied(boxes):\n    return union(boxes[\"a\"],\nboxes[\"b\"])\nprint(1)";
        assert_eq!(
            code_block(wrapped).unwrap(),
            "def satisfied(boxes):\n    return union(boxes[\"a\"],\nboxes[\"b\"])"
        );
        assert!(code_block("I would use the bowl's box.").is_err());
        assert!(code_block("```python\n```").is_err());
    }
}
