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
//!
//! ```
//! use myodyn_emg::chain::rms_envelope;
//! // The centred RMS of a ±1 square wave is 1 wherever the window is full.
//! let signal: Vec<f64> = (0..400).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
//! let envelope = rms_envelope(&signal, 2000.0, 0.075);
//! assert!((envelope[200] - 1.0).abs() < 1e-12);
//! ```

#![warn(missing_docs)]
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
/// Why a signal cannot be conditioned.
pub enum EmgError {
    #[error("{what}: the cutoff {cutoff_hz} Hz is not below the Nyquist frequency of a {sampling_rate} Hz signal; cutoffs must be below {} Hz", sampling_rate / 2.0)]
    /// A cutoff at or above the Nyquist frequency.
    Nyquist {
        /// The filter.
        what: String,
        /// Its cutoff (Hz).
        cutoff_hz: f64,
        /// The signal's rate (Hz).
        sampling_rate: f64,
    },
    #[error("the signal has {samples} samples but zero-phase filtering needs more than its padding: at least {needed}")]
    /// Too few samples to filter zero-phase.
    TooShort {
        /// Samples in the signal.
        samples: usize,
        /// Samples needed.
        needed: usize,
    },
    #[error("{0}")]
    /// A filter cannot be designed with these settings.
    Design(String),
    #[error("sample {index} is NaN (set allow_gaps = true to interpolate across gaps)")]
    /// A NaN sample where gaps are not allowed.
    Gap {
        /// The first missing sample.
        index: usize,
    },
    #[error("the signal has no finite samples")]
    /// No finite sample at all.
    NoData,
    #[error("no channels to process")]
    /// No channel was selected.
    NoChannels,
    #[error("channel '{channel}' ({sampling_rate} Hz): {source}")]
    /// An error in one channel.
    Channel {
        /// The channel.
        channel: String,
        /// Its rate (Hz).
        sampling_rate: f64,
        #[source]
        /// What went wrong.
        source: Box<EmgError>,
    },
}
