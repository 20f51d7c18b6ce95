//! myodyn-emg
