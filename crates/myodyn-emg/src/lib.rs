//! # myodyn-emg — from raw EMG volts to a normalised envelope
//!
//! The first stage of the myodyn flow. The chain, in this order (each step a function of its
//! own in [`chain`]):
//!
//! offset removal → band-pass → notch (mains and harmonics) → full-wave rectification →
//! envelope (centred RMS window or zero-phase low-pass) → ÷ MVC peak.
//!
//! Filters follow scipy exactly: [`design::butter`] is `scipy.signal.butter(..., output='sos')`
//! and [`filter::sosfiltfilt`] is `scipy.signal.sosfiltfilt` with its defaults. Signal-quality
//! checks (clipping, flat channels, mains noise, mean and median frequency, baseline noise)
//! are in [`quality`]. This crate knows nothing of files or muscles.

pub mod chain;
pub mod design;
pub mod filter;
pub mod quality;

pub use chain::{
    defaults, ChainSettings, EmgChain, EnvelopeSettings, GapPolicy, NotchSettings, Offset,
};
pub use design::{butter, FilterKind, Section};
pub use filter::{sosfilt, sosfilt_zi, sosfiltfilt};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EmgError {
    #[error("{what}: the cutoff {cutoff_hz} Hz is not below the Nyquist frequency of a {sampling_rate} Hz signal; cutoffs must be below {} Hz", sampling_rate / 2.0)]
    Nyquist {
        what: String,
        cutoff_hz: f64,
        sampling_rate: f64,
    },
    #[error("the signal has {samples} samples but zero-phase filtering needs more than its padding: at least {needed}")]
    TooShort { samples: usize, needed: usize },
    #[error("{0}")]
    Design(String),
    #[error("sample {index} is NaN (set allow_gaps = true to interpolate across gaps)")]
    Gap { index: usize },
    #[error("the signal has no finite samples")]
    NoData,
    #[error("no channels to process")]
    NoChannels,
    #[error("channel '{channel}' ({sampling_rate} Hz): {source}")]
    Channel {
        channel: String,
        sampling_rate: f64,
        #[source]
        source: Box<EmgError>,
    },
}
