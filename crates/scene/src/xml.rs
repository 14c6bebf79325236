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

/// 1-based line where `node` starts.
pub(crate) fn line_of(doc: &roxmltree::Document, node: roxmltree::Node) -> usize {
    doc.text_pos_at(node.range().start).row as usize
}
