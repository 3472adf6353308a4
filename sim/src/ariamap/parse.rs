//! Reading the text of an ARIA map.

use super::{AriaMap, AriaMapError, MapObject, ObjectRole};
use crate::geometry::Pose;
use glam::DVec2;
use std::collections::{HashMap, HashSet};
use std::path::Path;

/// Reads and parses a map file. Bytes that are not UTF-8 (labels written in another code page)
/// are replaced, never refused.
pub fn read(path: &Path) -> Result<AriaMap, AriaMapError> {
    let bytes = std::fs::read(path).map_err(|source| AriaMapError::Read { path: path.to_path_buf(), source })?;
    parse(&String::from_utf8_lossy(&bytes), path)
}

/// Which section a line is in.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Section {
    Metadata,
    /// `DATA` (`true`: the default sensor's) or `<sensor>_DATA`.
    Points(bool),
    /// `LINES` or `<sensor>_LINES`.
    Lines(bool),
}

/// A `NumPoints`/`NumLines` value and its line.
type Count = Option<(u64, usize)>;

/// Parses map text; `path` names the file in errors.
pub fn parse(text: &str, path: &Path) -> Result<AriaMap, AriaMapError> {
    let file = path.to_path_buf();
    let bad = |line: usize, what: &str, expected: &'static str, text: &str| AriaMapError::BadNumbers {
        path: file.clone(),
        line,
        what: what.to_string(),
        expected,
        text: text.to_string(),
    };
    let mut lines = text.split('\n').enumerate().map(|(k, l)| (k + 1, l.trim()));
    let intro = loop {
        match lines.next() {
            None => return Err(AriaMapError::NoIntro { path: file, line: 0, text: String::new() }),
            Some((_, "")) => continue,
            Some((n, l)) => {
                let token = l.split_whitespace().next().unwrap_or("");
                if !token.starts_with("2D-Map") {
                    return Err(AriaMapError::NoIntro { path: file, line: n, text: clip(l) });
                }
                break token.to_string();
            }
        }
    };
    let mut map = AriaMap {
        intro,
        resolution_m: None,
        points: Vec::new(),
        lines: Vec::new(),
        objects: Vec::new(),
        other_sensor_data: 0,
        skipped_lines: 0,
    };
    let (mut num_points, mut num_lines): (Count, Count) = (None, None);
    let mut types = DeclaredTypes::default();
    // Cairns are resolved once every MapInfo line is known, wherever it stands.
    let mut cairns: Vec<(usize, String)> = Vec::new();
    let mut section = Section::Metadata;
    for (n, line) in lines {
        if line.is_empty() {
            continue;
        }
        if let Some(next) = section_intro(line) {
            section = next;
            continue;
        }
        let numbers = || line.split_whitespace().map(number).collect::<Option<Vec<f64>>>();
        match section {
            Section::Points(default) => {
                let Some(v) = numbers().filter(|v| v.len() >= 2) else {
                    return Err(bad(n, "DATA point", "two numbers 'x y' in mm", line));
                };
                if default {
                    map.points.push(DVec2::new(v[0], v[1]) * 1e-3);
                } else {
                    map.other_sensor_data += 1;
                }
            }
            Section::Lines(default) => {
                let Some(v) = numbers().filter(|v| v.len() >= 4) else {
                    return Err(bad(n, "LINES line", "four numbers 'x1 y1 x2 y2' in mm", line));
                };
                if default {
                    map.lines.push([DVec2::new(v[0], v[1]) * 1e-3, DVec2::new(v[2], v[3]) * 1e-3]);
                } else {
                    map.other_sensor_data += 1;
                }
            }
            Section::Metadata => {
                let Some((key, value)) = line.split_once(':') else {
                    map.skipped_lines += 1;
                    continue;
                };
                let value = value.trim();
                let values = || value.split_whitespace().map(number).collect::<Option<Vec<f64>>>();
                match key.trim() {
                    "Resolution" => match values().as_deref() {
                        Some(&[r, ..]) if r > 0.0 => map.resolution_m = Some(r * 1e-3),
                        _ => return Err(bad(n, "Resolution", "a positive number of mm", line)),
                    },
                    key @ ("NumPoints" | "NumLines") => {
                        let count = match values().as_deref() {
                            Some(&[c, ..]) if c >= 0.0 && c.fract() == 0.0 => (c as u64, n),
                            _ => return Err(bad(n, key, "a whole number", line)),
                        };
                        if key == "NumPoints" {
                            num_points = Some(count);
                        } else {
                            num_lines = Some(count);
                        }
                    }
                    key @ ("MinPos" | "MaxPos" | "LineMinPos" | "LineMaxPos") => {
                        if values().is_none_or(|v| v.len() < 2) {
                            return Err(bad(n, key, "two numbers 'x y' in mm", line));
                        }
                        // The extent is computed from the data, as ARIA recommends.
                    }
                    "Cairn" => cairns.push((n, value.to_string())),
                    "MapInfo" => types.declare(&tokens(value)),
                    _ => map.skipped_lines += 1,
                }
            }
        }
    }
    for (field, section, count, found) in
        [("NumPoints", "DATA", num_points, map.points.len()), ("NumLines", "LINES", num_lines, map.lines.len())]
    {
        if let Some((declared, line)) = count
            && declared != found as u64
        {
            return Err(AriaMapError::CountMismatch { path: file, line, field, section, declared, found });
        }
    }
    for (line, text) in cairns {
        match cairn(&text, line, &types) {
            Ok(Some(object)) => map.objects.push(object),
            Ok(None) => map.skipped_lines += 1,
            Err((what, expected)) => return Err(bad(line, &what, expected, &format!("Cairn: {text}"))),
        }
    }
    Ok(map)
}

/// The section a line opens, if it is a section intro.
fn section_intro(line: &str) -> Option<Section> {
    if line.contains(char::is_whitespace) {
        return None;
    }
    match line {
        "DATA" => Some(Section::Points(true)),
        "LINES" => Some(Section::Lines(true)),
        l if l.ends_with("_DATA") => Some(Section::Points(false)),
        l if l.ends_with("_LINES") => Some(Section::Lines(false)),
        _ => None,
    }
}

/// A finite number (ARIA writes integers; decimals are accepted).
fn number(token: &str) -> Option<f64> {
    token.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Splits on spaces, keeping quoted text together and dropping the quotes (`"Label=A B"` and
/// `Label="A B"` are both one token `Label=A B`), as ARIA's argument builder does.
fn tokens(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut current = String::new();
    let (mut quoted, mut started) = (false, false);
    for c in text.chars() {
        match c {
            '"' => {
                quoted = !quoted;
                started = true;
            }
            c if c.is_whitespace() && !quoted => {
                if started {
                    out.push(std::mem::take(&mut current));
                    started = false;
                }
            }
            c => {
                current.push(c);
                started = true;
            }
        }
    }
    if started {
        out.push(current);
    }
    out
}

/// Custom object types the map's `MapInfo:` lines declare, by what they are in a simulator.
#[derive(Debug, Default)]
struct DeclaredTypes {
    /// `SectorType`s with `Sim.Obstacle=yes`.
    obstacles: HashSet<String>,
    /// `BoundaryType`s with `IsData=1`.
    walls: HashSet<String>,
}

impl DeclaredTypes {
    fn declare(&mut self, tokens: &[String]) {
        let Some((class, params)) = tokens.split_first() else { return };
        let params: HashMap<&str, &str> = params.iter().filter_map(|t| t.split_once('=')).collect();
        let Some(name) = params.get("Name") else { return };
        match class.as_str() {
            "SectorType" if params.get("Sim.Obstacle").is_some_and(|v| v.eq_ignore_ascii_case("yes")) => {
                self.obstacles.insert(name.to_string());
            }
            "BoundaryType" if params.get("IsData").is_some_and(|v| v.trim() == "1") => {
                self.walls.insert(name.to_string());
            }
            _ => {}
        }
    }

    fn role(&self, kind: &str, has_from_to: bool) -> ObjectRole {
        match kind {
            "RobotHome" => ObjectRole::Start { heading: !has_from_to },
            "Dock" | "GoalWithHeading" => ObjectRole::Start { heading: true },
            "Goal" => ObjectRole::Start { heading: false },
            "ForbiddenLine" | "ForbiddenArea" => ObjectRole::Forbidden,
            "Sim.BoxObstacle" | "BoxObstacle" => ObjectRole::Obstacle,
            "Reflector" => ObjectRole::Wall,
            k if self.obstacles.contains(k) => ObjectRole::Obstacle,
            k if self.walls.contains(k) => ObjectRole::Wall,
            _ => ObjectRole::Other,
        }
    }
}

/// A `Cairn:` line's object; `None` for an object of no use here that is too short to read.
/// The error names what is wrong.
fn cairn(text: &str, line: usize, types: &DeclaredTypes) -> Result<Option<MapObject>, (String, &'static str)> {
    let t = tokens(text);
    let kind = t.first().cloned().unwrap_or_default();
    let has_from_to = t.len() >= 11;
    let role = types.role(&kind, has_from_to);
    let what = || format!("Cairn {kind}");
    if t.len() < 7 {
        return match role {
            ObjectRole::Other | ObjectRole::Forbidden => Ok(None),
            _ => Err((what(), "'type x y theta \"desc\" \"icon\" \"name\"' and, for a box or line, 'x1 y1 x2 y2'")),
        };
    }
    let pose = (number(&t[1]), number(&t[2]), number(&t[3]));
    let from_to = has_from_to.then(|| (number(&t[7]), number(&t[8]), number(&t[9]), number(&t[10])));
    let pose = match pose {
        (Some(x), Some(y), Some(th)) => Pose::new(x * 1e-3, y * 1e-3, th.to_radians()),
        _ if role == ObjectRole::Other => return Ok(None),
        _ => return Err((what(), "numbers for x, y (mm) and theta (degrees)")),
    };
    let from_to = match from_to {
        None => None,
        Some((Some(x1), Some(y1), Some(x2), Some(y2))) => Some([DVec2::new(x1, y1) * 1e-3, DVec2::new(x2, y2) * 1e-3]),
        Some(_) if role == ObjectRole::Other => return Ok(None),
        Some(_) => return Err((what(), "numbers for the corners x1 y1 x2 y2 (mm)")),
    };
    if from_to.is_none() && matches!(role, ObjectRole::Obstacle | ObjectRole::Wall) {
        return Err((what(), "the corners or ends 'x1 y1 x2 y2' (mm) after the name"));
    }
    Ok(Some(MapObject { kind, role, pose, name: t[6].clone(), from_to, line }))
}

/// A line cut short for an error message.
fn clip(text: &str) -> String {
    let mut s: String = text.chars().take(60).collect();
    if s.len() < text.len() {
        s.push_str("...");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_keep_quoted_text_together() {
        assert_eq!(tokens(r#"Goal 1 2 0 "" ICON "Room 12""#), ["Goal", "1", "2", "0", "", "ICON", "Room 12"]);
        assert_eq!(tokens(r#"SectorType "Name=A B" Label="C D" X=1"#), ["SectorType", "Name=A B", "Label=C D", "X=1"]);
        assert!(tokens("   ").is_empty());
    }

    #[test]
    fn section_intros() {
        assert_eq!(section_intro("DATA"), Some(Section::Points(true)));
        assert_eq!(section_intro("sonar_LINES"), Some(Section::Lines(false)));
        assert_eq!(section_intro("1 2"), None);
        assert_eq!(section_intro("Cairn: DATA"), None);
    }
}
