//! One module per subcommand.

pub mod build;
pub mod collection;
pub mod demo;
pub mod descriptors;
pub mod eval_transfer;
pub mod info;
pub mod pointmap;
pub mod spectrum;
pub mod transfer;
pub mod transfer_seg;
