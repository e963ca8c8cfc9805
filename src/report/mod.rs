//! The study report: a small document model written as Markdown and as self-contained
//! HTML ([`Document`], [`Block`]), and the narrative of a study ([`document`]).

mod document;
mod narrative;

pub use document::{base64_encode, Block, Document};
pub use narrative::document;
