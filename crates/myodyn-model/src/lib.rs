//! myodyn-model
