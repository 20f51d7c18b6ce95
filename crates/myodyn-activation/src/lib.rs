//! myodyn-activation
