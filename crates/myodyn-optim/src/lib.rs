//! myodyn-optim
