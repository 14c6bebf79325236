//! XML parsing shared by the Argoverse 1 map and CommonRoad readers.

use std::path::Path;

use crate::error::{ErrorKind, Result, SceneError};

/// Parses `text`; a file that ends before its root element closes is reported as
/// truncated at its last line, any other syntax error at its own line.
pub(crate) fn parse<'i>(path: &Path, text: &'i str) -> Result<roxmltree::Document<'i>> {
    if text.trim().is_empty() {
        return Err(SceneError::in_file(path, ErrorKind::Empty));
    }
    roxmltree::Document::parse(text).map_err(|e| match e {
        roxmltree::Error::UnclosedRootNode | roxmltree::Error::UnexpectedEndOfStream => {
            SceneError::at_line(
                path,
                text.lines().count().max(1),
                ErrorKind::Truncated("the XML ends before its root element is closed".into()),
            )
        }
        other => SceneError::at_line(
            path,
            other.pos().row as usize,
            ErrorKind::Invalid(format!("malformed XML: {other}")),
        ),
    })
}

/// Line numbers of a document's nodes in O(log lines) each (roxmltree's own
/// `text_pos_at` scans from the start: quadratic over a map's elements).
pub(crate) struct Lines {
    /// Byte offset where each line after the first starts.
    starts: Vec<usize>,
}

impl Lines {
    /// Indexes the newlines of `text` (the text the document was parsed from).
    pub(crate) fn new(text: &str) -> Self {
        Self {
            starts: text
                .bytes()
                .enumerate()
                .filter(|&(_, b)| b == b'\n')
                .map(|(i, _)| i + 1)
                .collect(),
        }
    }

    /// 1-based line where `node` starts.
    pub(crate) fn of(&self, node: roxmltree::Node) -> usize {
        1 + self.starts.partition_point(|&s| s <= node.range().start)
    }
}
