//! Markdown tables, padded so that they also read well in a terminal.

/// A table: a header and rows of cells; the leading label columns (one unless told) are
/// left-aligned, the rest, numbers, right-aligned.
#[derive(Debug, Clone, Default)]
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
    left: usize,
}

impl Table {
    /// A table with these column titles.
    pub fn new<S: Into<String>>(header: impl IntoIterator<Item = S>) -> Self {
        Self { header: header.into_iter().map(Into::into).collect(), rows: Vec::new(), left: 1 }
    }

    /// The same with the first `n` columns left-aligned.
    pub fn left_aligned(self, n: usize) -> Self {
        Self { left: n, ..self }
    }

    /// Adds a row; missing cells are left empty, extra cells are an error of the caller.
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) {
        let mut row: Vec<String> = cells.into_iter().map(Into::into).collect();
        debug_assert!(row.len() <= self.header.len(), "{row:?} has more cells than {:?}", self.header);
        row.resize(self.header.len(), String::new());
        self.rows.push(row);
    }

    /// The table as GitHub-flavoured markdown, ending in a newline.
    pub fn to_markdown(&self) -> String {
        let escape = |s: &str| s.replace('|', "\\|");
        let header: Vec<String> = self.header.iter().map(|s| escape(s)).collect();
        let rows: Vec<Vec<String>> = self.rows.iter().map(|r| r.iter().map(|s| escape(s)).collect()).collect();
        let widths: Vec<usize> = (0..header.len())
            .map(|c| {
                let cells = std::iter::once(&header[c]).chain(rows.iter().map(|r| &r[c]));
                cells.map(|s| s.chars().count()).max().unwrap_or(0).max(3)
            })
            .collect();
        let line = |cells: &[String]| {
            let padded: Vec<String> = cells
                .iter()
                .zip(&widths)
                .enumerate()
                .map(|(c, (s, &w))| if c < self.left { format!("{s:<w$}") } else { format!("{s:>w$}") })
                .collect();
            format!("| {} |\n", padded.join(" | "))
        };
        let mut out = line(&header);
        let rule: Vec<String> = widths
            .iter()
            .enumerate()
            .map(|(c, &w)| if c < self.left { "-".repeat(w) } else { format!("{}:", "-".repeat(w - 1)) })
            .collect();
        out.push_str(&format!("| {} |\n", rule.join(" | ")));
        for r in &rows {
            out.push_str(&line(r));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pads_aligns_and_escapes() {
        let mut t = Table::new(["pose", "SMAE"]);
        t.row(["(0, 0, 45)", "600.0 ✓"]);
        t.row(["a|b"]);
        let md = t.to_markdown();
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines[0], "| pose       |    SMAE |");
        assert_eq!(lines[1], "| ---------- | ------: |");
        assert_eq!(lines[2], "| (0, 0, 45) | 600.0 ✓ |");
        assert_eq!(lines[3], "| a\\|b       |         |");
        assert!(md.ends_with('\n'));
        // Every line has the same number of characters, so the columns line up.
        let len = lines[0].chars().count();
        assert!(lines.iter().all(|l| l.chars().count() == len), "{md}");
        let mut t = Table::new(["#", "pose", "time"]).left_aligned(2);
        t.row(["1", "(0, 0, 45°)", "6.0"]);
        assert_eq!(t.to_markdown().lines().nth(1), Some("| --- | ----------- | ---: |"));
    }
}
