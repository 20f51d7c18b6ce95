//! The data rows of a text table read many cells at a time, where the processor allows it
//! (x86-64 with AVX2, checked at run time): the hot loop of reading every .sto, .mot and CSV.
//!
//! Two passes over a chunk of whole lines. The first finds every separator and line end,
//! 32 bytes at a time, into a list of positions; with each cell's start and length known
//! beforehand the cells no longer wait on one another. The second reads the cells: eight at a
//! time where the processor has AVX-512 (up to 16 bytes each, or up to 32: 17 to 19 digits,
//! as numpy's `savetxt`, pandas and MATLAB print them), else two at a time in one 256-bit
//! register where both have up to 16 bytes, else one at a time (up to 32 bytes). A cell's
//! *shape* — which of its bytes are not digits and what they are (`-`, `.`, `e`, spaces), and
//! its length — decides everything but the digits: where the significand's digits are, how
//! many follow the point, where the exponent's digits are, the signs. Shapes repeat (a file
//! holds a few dozen), so each is worked out once, by a plain byte-by-byte reading, and kept
//! in a small table; a cell then costs a table lookup, byte shuffles that line its digits
//! up, and three multiply-add steps that turn sixteen digits into an integer. The value is
//! Clinger's exact fast path (a significand up to 2^53 times or divided by an exact power of
//! ten up to 10^22: one correctly rounded operation) or, past it, the Eisel–Lemire algorithm
//! (a 64 × 128-bit product with a table of powers of five; for eight wide cells in eight
//! vector lanes): the same f64 as `str::parse`.
//!
//! Anything else — a row with another number of cells, a cell longer than 32 bytes or with
//! more than 19 significant digits, a gap, `NaN`, a number near a tie that 128 bits do not
//! decide, a subnormal, the last bytes of a chunk — is left to the row-by-row reader of
//! `text.rs` (this returns where it stopped), so its results and its errors are those of
//! that reader.

// The shapes, the number conversions and the passes' tail serve the x86-64 reader only;
// elsewhere `FastRows::new` gives None and they go unused.
#![cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]

use crate::text::{Window, POWERS_OF_TEN};

/// The cells of a chunk's rows, read where they are plain numbers.
pub(crate) struct FastRows<'a> {
    text: &'a [u8],
    separator: u8,
    n_columns: usize,
    /// Where every separator and line end of `text` is, and every line end.
    ends: Vec<u32>,
    line_ends: Vec<u32>,
    /// The shapes worked out so far: empty until rows are first read (then this thread's).
    shapes: Vec<Shape>,
    wide_shapes: Vec<WideShape>,
    /// Where empty and NaN cells are gaps (`allow_gaps`): the time column, which takes none.
    gaps: Option<usize>,
    /// Whether a row's cells are read eight at a time (AVX-512 F, BW, DQ, VL and CD).
    eight_at_a_time: bool,
    /// Reads in a row that stopped at once. Past a few (a column of NaN, cells too long)
    /// the rows are left to the row-by-row reader, and only one read in 64 tries again (the
    /// rows may change: NaN only at the start of a recording).
    fruitless: usize,
}

/// Whether the vector reader is used where the processor allows (tests compare it with the
/// row-by-row reader by turning it off).
pub(crate) static ENABLED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// Whether cells are read eight at a time where the processor allows (tests compare it with
/// two at a time by turning it off).
pub(crate) static EIGHT_ENABLED: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(true);

impl<'a> FastRows<'a> {
    /// A reader of `text` (whole lines) whose rows hold `n_columns` cells separated by
    /// `separator` — `b' '` for runs of spaces (the first space of a run after a cell ends
    /// it; the others lead the next cell) —, where `gaps` is the time column's index if
    /// empty and NaN cells are gaps (read as NaN in every other column) and None if they
    /// stop the reader; None where this processor has no AVX2 and BMI2, or the text is too
    /// long for 32-bit positions.
    pub fn new(
        text: &'a [u8],
        separator: u8,
        n_columns: usize,
        gaps: Option<usize>,
    ) -> Option<FastRows<'a>> {
        if n_columns == 0
            || text.len() >= u32::MAX as usize
            || !ENABLED.load(std::sync::atomic::Ordering::Relaxed)
        {
            return None;
        }
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("bmi1")
                && std::arch::is_x86_feature_detected!("bmi2")
            {
                // This thread's lists from its last chunk, if any: fresh pages for every
                // block cost more than the reading.
                let (mut ends, mut line_ends) = SPARE_ENDS.take();
                // SAFETY: the processor has the features the function is compiled for.
                unsafe { cell_ends(text, separator, &mut ends, &mut line_ends) };
                let eight_at_a_time = EIGHT_ENABLED.load(std::sync::atomic::Ordering::Relaxed)
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512bw")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512cd");
                return Some(FastRows {
                    text,
                    separator,
                    n_columns,
                    ends,
                    line_ends,
                    // Taken when the rows are read: a block's chunks are all prepared before
                    // any is read, and one thread reads one chunk at a time.
                    shapes: Vec::new(),
                    wide_shapes: Vec::new(),
                    gaps,
                    eight_at_a_time,
                    fruitless: 0,
                });
            }
        }
        None
    }

    /// The line ends of the text (its count of `\n`).
    pub fn line_count(&self) -> usize {
        self.line_ends.len()
    }

    /// Read rows from byte `from` (a line's start; its line number `line`) into `out` while
    /// every cell of a row is a plain number: where it stopped (the start of a row it could
    /// not read, or the end of the text) and that row's line number.
    pub fn read(&mut self, from: usize, line: usize, out: &mut Window) -> (usize, usize) {
        if self.fruitless > 64 && !self.fruitless.is_multiple_of(64) {
            self.fruitless += 1;
            return (from, line);
        }
        if self.shapes.is_empty() {
            // This thread's tables from its last chunk, if any. A shape's key decides it
            // wholly: those worked out before stay right.
            let (mut shapes, mut wide_shapes) = SPARE_SHAPES.take();
            shapes.resize(SHAPE_SLOTS, NO_SHAPE);
            wide_shapes.resize(WIDE_SHAPE_SLOTS, NO_WIDE_SHAPE);
            (self.shapes, self.wide_shapes) = (shapes, wide_shapes);
        }
        let next = self.ends.partition_point(|&end| (end as usize) < from);
        let next_line = self.line_ends.partition_point(|&end| (end as usize) < from);
        // SAFETY: `new` made this reader only where the processor has the features.
        #[cfg(target_arch = "x86_64")]
        let (stop, stop_line) = unsafe {
            if self.eight_at_a_time {
                avx2::read_rows_eight(self, from, (next, next_line), line, out)
            } else {
                avx2::read_rows(self, from, (next, next_line), line, out)
            }
        };
        #[cfg(not(target_arch = "x86_64"))]
        let (stop, stop_line) = (from, line);
        if stop_line == line {
            self.fruitless += 1;
        } else {
            self.fruitless = 0;
        }
        (stop, stop_line)
    }
}

thread_local! {
    /// The positions of a thread's last chunk and the shapes it read, kept for its next.
    static SPARE_ENDS: std::cell::Cell<(Vec<u32>, Vec<u32>)> =
        const { std::cell::Cell::new((Vec::new(), Vec::new())) };
    static SPARE_SHAPES: std::cell::Cell<(Vec<Shape>, Vec<WideShape>)> =
        const { std::cell::Cell::new((Vec::new(), Vec::new())) };
}

impl Drop for FastRows<'_> {
    fn drop(&mut self) {
        SPARE_ENDS.set((
            std::mem::take(&mut self.ends),
            std::mem::take(&mut self.line_ends),
        ));
        if !self.shapes.is_empty() {
            SPARE_SHAPES.set((
                std::mem::take(&mut self.shapes),
                std::mem::take(&mut self.wide_shapes),
            ));
        }
    }
}

/// What a cell's shape says of its number, for the two kinds of shape.
#[derive(Clone, Copy)]
struct Form {
    /// Whether the shape is a plain number the vector reader reads.
    valid: bool,
    /// Digits after the decimal point (the significand's power of ten).
    fraction_digits: i32,
    /// The sign bit of the value (bit 63), or 0.
    sign_bit: u64,
    /// -1 where the exponent is negative, else 0.
    exponent_negative: i32,
    /// Whether the cell is empty (but for spaces) or NaN: a gap where gaps are allowed.
    gap: bool,
}

const NO_FORM: Form = Form {
    valid: false,
    fraction_digits: 0,
    sign_bit: 0,
    exponent_negative: 0,
    gap: false,
};

/// A cell's shape: its bytes that are not digits and its length, and what follows from them;
/// for cells of up to 16 bytes, read two to a register.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Shape {
    /// The cell's 16 bytes less b'0' with digits as 0 (no other byte is) and bytes past its
    /// end as 0.
    low: u64,
    high: u64,
    length: u32,
    /// The length and the form in one word, for the reader of eight cells at a time
    /// ([`packed_form`]).
    packed: u64,
    /// Byte shuffles that put the significand's digits (the point left out), and the
    /// exponent's, at the end of 16 bytes; -128 gives a zero byte.
    significand_shuffle: [i8; 16],
    exponent_shuffle: [i8; 16],
    form: Form,
}

const NO_SHAPE: Shape = Shape {
    low: u64::MAX,
    high: u64::MAX,
    length: u32::MAX,
    packed: PACKED_LENGTH,
    form: NO_FORM,
    significand_shuffle: [-128; 16],
    exponent_shuffle: [-128; 16],
};

/// The shape of a cell of up to 32 bytes (numbers printed with 17 to 19 digits: numpy's
/// `savetxt`, pandas, MATLAB), read one to a register.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct WideShape {
    /// The cell's 32 bytes as in [`Shape`].
    key: [u64; 4],
    length: u32,
    form: Form,
    /// The form and length in one word ([`wide_packed_form`]), for the reader of eight
    /// wide cells.
    packed: u64,
    /// Byte shuffles of the cell's first 16 bytes and of its last 16 (each seen by both
    /// halves of the register) whose union holds, in the low half, the significand's last
    /// 16 digits at its end; in the high half its digits before those at byte 7 and the
    /// exponent's at byte 15.
    from_first: [i8; 32],
    from_second: [i8; 32],
    /// The significand's leading digits past the 19 a u64 holds (`0.000123…` printed with
    /// 17 digits): they must be zeros.
    zeros: [u8; 32],
}

const NO_WIDE_SHAPE: WideShape = WideShape {
    key: [u64::MAX; 4],
    length: u32::MAX,
    form: NO_FORM,
    packed: PACKED_LENGTH,
    from_first: [-128; 32],
    from_second: [-128; 32],
    zeros: [0; 32],
};

// The reader of eight cells at a time reads what it needs of a shape from the slot's first 64
// bytes, one cache line: the key's two words and the packed form as the first 32 bytes, the
// two shuffles as the next 32.
const _: () = assert!(
    std::mem::size_of::<Shape>() == 128
        && std::mem::offset_of!(Shape, low) == 0
        && std::mem::offset_of!(Shape, high) == 8
        && std::mem::offset_of!(Shape, packed) == 24
        && std::mem::offset_of!(Shape, significand_shuffle) == 32
        && std::mem::offset_of!(Shape, exponent_shuffle) == 48
);

/// [`Shape::packed`]: the digits after the point in bits 0–7, whether the exponent is
/// negative in bit 8, whether the shape is a plain number in bit 9, whether it is a gap (empty
/// but for spaces, or NaN) in bit 10, the length in bits 16–23
/// (all ones for a shape of more than 16 bytes, or none), the value's sign in bit 63.
fn packed_form(form: &Form, length: u32) -> u64 {
    let length = if length <= 16 {
        u64::from(length) << 16
    } else {
        PACKED_LENGTH
    };
    let fraction_digits = (form.fraction_digits as u64).min(0xFF);
    fraction_digits
        | u64::from(form.exponent_negative != 0) << 8
        | u64::from(form.valid) << 9
        | u64::from(form.gap) << 10
        | length
        | form.sign_bit
}

/// [`packed_form`] with the whole length in bits 16–23 (all ones past 254), for wide shapes.
fn wide_packed_form(form: &Form, length: u32) -> u64 {
    packed_form(form, 0) | u64::from(length.min(0xFF)) << 16
}

/// The length bits of [`Shape::packed`] all set: no cell of up to 16 bytes has the shape.
const PACKED_LENGTH: u64 = 0xFF << 16;

/// Slots in the tables of shapes (powers of two).
const SHAPE_SLOTS: usize = 1024;
const WIDE_SHAPE_SLOTS: usize = 512;

/// Significand digits a wide cell may have: 10^19 - 1 is the largest such u64.
const MOST_SIGNIFICAND_DIGITS: usize = 19;

#[inline(always)]
fn slot_of(low: u64, high: u64, length: u32) -> usize {
    let mixed = low ^ high.rotate_left(23) ^ u64::from(length);
    (mixed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 54) as usize & (SHAPE_SLOTS - 1)
}

/// The slot of a wide shape: its 32-byte key folded to two words (`low` and `high`), and its
/// length.
fn wide_slot_of(low: u64, high: u64, length: u32) -> usize {
    let mixed = low ^ high.rotate_left(29) ^ u64::from(length);
    (mixed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 55) as usize & (WIDE_SHAPE_SLOTS - 1)
}

/// A wide cell's significand from its digit sums: `low` holds its last 16 digits as two
/// eight-digit halves (high half first), `high`'s low half the digits before those.
fn wide_significand(low: u64, high: u64) -> u64 {
    (high & 0xFFFF_FFFF) * 10_000_000_000_000_000 + (low & 0xFFFF_FFFF) * 100_000_000 + (low >> 32)
}

/// Where a plain number's parts are in a cell.
struct Layout {
    negative: bool,
    /// The positions of the significand's digits (the point left out), first to last.
    significand: Vec<usize>,
    fraction_digits: usize,
    exponent: std::ops::Range<usize>,
    exponent_negative: bool,
}

/// Read a cell written with every digit as '0':
/// `[spaces][sign]digits[.digits][(e|E)[sign]digits(1–3)][spaces]` with at least one
/// significand digit; None for anything else.
fn layout_of(bytes: &[u8]) -> Option<Layout> {
    let end = bytes.len();
    let is_digit = |i: usize| bytes[i] == b'0';
    let mut i = 0;
    while i < end && bytes[i] == b' ' {
        i += 1;
    }
    let negative = i < end && bytes[i] == b'-';
    if i < end && (bytes[i] == b'-' || bytes[i] == b'+') {
        i += 1;
    }
    let mut point = None;
    let mut significand = Vec::new();
    while i < end && (is_digit(i) || (bytes[i] == b'.' && point.is_none())) {
        if is_digit(i) {
            significand.push(i);
        } else {
            point = Some(i);
        }
        i += 1;
    }
    let significand_end = i;
    if significand.is_empty() {
        return None;
    }
    let mut exponent_negative = false;
    let mut exponent = significand_end..significand_end;
    if i < end && bytes[i] | 0x20 == b'e' {
        i += 1;
        if i < end && (bytes[i] == b'-' || bytes[i] == b'+') {
            exponent_negative = bytes[i] == b'-';
            i += 1;
        }
        let start = i;
        while i < end && is_digit(i) {
            i += 1;
        }
        if !(1..=3).contains(&(i - start)) {
            return None;
        }
        exponent = start..i;
    }
    while i < end && bytes[i] == b' ' {
        i += 1;
    }
    (i == end).then(|| Layout {
        negative,
        fraction_digits: point.map_or(0, |p| significand_end - p - 1),
        significand,
        exponent,
        exponent_negative,
    })
}

impl Layout {
    fn form(&self) -> Form {
        Form {
            valid: true,
            fraction_digits: self.fraction_digits as i32,
            sign_bit: u64::from(self.negative) << 63,
            exponent_negative: -i32::from(self.exponent_negative),
            gap: false,
        }
    }
}

/// Whether a cell (no digits in it, so its key is its bytes) is a gap as the row-by-row reader
/// reads one: nothing but spaces, or what `str::parse` reads as NaN, between spaces.
fn is_gap(bytes: &[u8]) -> bool {
    let start = bytes.iter().position(|b| *b != b' ').unwrap_or(bytes.len());
    let end = bytes
        .iter()
        .rposition(|b| *b != b' ')
        .map_or(start, |k| k + 1);
    let text = &bytes[start..end];
    text.is_empty()
        || std::str::from_utf8(text).is_ok_and(|t| t.parse::<f64>().is_ok_and(f64::is_nan))
}

/// The cell's bytes from its key: digits as '0', bytes past its end as 0.
fn bytes_of_key(words: &[u64], length: u32) -> Vec<u8> {
    let mut bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    bytes.truncate(length as usize);
    for byte in &mut bytes {
        *byte = byte.wrapping_add(b'0');
    }
    bytes
}

/// Work out the shape of a cell of up to 16 bytes.
fn shape_of(low: u64, high: u64, length: u32) -> Shape {
    let mut shape = Shape {
        low,
        high,
        length,
        ..NO_SHAPE
    };
    if length > 16 {
        return shape;
    }
    let bytes = bytes_of_key(&[low, high], length);
    let Some(layout) = layout_of(&bytes) else {
        shape.form.gap = is_gap(&bytes);
        shape.packed = packed_form(&shape.form, length);
        return shape;
    };
    // Right-aligned: the last digit in byte 15.
    for (k, &from) in layout.significand.iter().rev().enumerate() {
        shape.significand_shuffle[15 - k] = from as i8;
    }
    for (k, from) in layout.exponent.clone().rev().enumerate() {
        shape.exponent_shuffle[15 - k] = from as i8;
    }
    shape.form = layout.form();
    shape.packed = packed_form(&shape.form, length);
    shape
}

/// Work out the shape of a cell of up to 32 bytes.
fn wide_shape_of(key: [u64; 4], length: u32) -> WideShape {
    let mut shape = wide_form_of(key, length);
    shape.packed = wide_packed_form(&shape.form, length);
    shape
}

/// [`wide_shape_of`] but for its packed form.
fn wide_form_of(key: [u64; 4], length: u32) -> WideShape {
    let mut shape = WideShape {
        key,
        length,
        ..NO_WIDE_SHAPE
    };
    if length > 32 {
        return shape;
    }
    let bytes = bytes_of_key(&key, length);
    let Some(layout) = layout_of(&bytes) else {
        shape.form.gap = is_gap(&bytes);
        return shape;
    };
    let excess = layout
        .significand
        .len()
        .saturating_sub(MOST_SIGNIFICAND_DIGITS);
    for &at in &layout.significand[..excess] {
        shape.zeros[at] = 0xFF;
    }
    let mut put = |to: usize, from: usize| {
        if from < 16 {
            shape.from_first[to] = from as i8;
        } else {
            shape.from_second[to] = (from - 16) as i8;
        }
    };
    for (k, &from) in layout.significand[excess..].iter().rev().enumerate() {
        put(if k < 16 { 15 - k } else { 23 - (k - 16) }, from);
    }
    for (k, from) in layout.exponent.clone().rev().enumerate() {
        put(31 - k, from);
    }
    shape.form = layout.form();
    shape
}

/// The decimal power of a cell of `form` whose exponent's digits spell `exponent`.
#[inline(always)]
fn power_of(form: &Form, exponent: i32) -> i32 {
    ((exponent ^ form.exponent_negative) - form.exponent_negative) - form.fraction_digits
}

/// The value of a cell of `form` whose digits spell `significand` and `exponent`, and
/// whether it is read exactly: Clinger's fast path, or Eisel–Lemire past it; a gap is NaN,
/// read where `gaps` allows.
#[inline(always)]
fn value_of(form: &Form, significand: u64, exponent: i32, gaps: bool) -> (f64, bool) {
    let power = power_of(form, exponent);
    let exact = form.valid & (significand <= 1 << 53) & ((power + 22) as u32 <= 44);
    let digits = significand as f64;
    let divided = digits / POWERS_OF_TEN[(-power).clamp(0, 22) as usize];
    let multiplied = digits * POWERS_OF_TEN[power.clamp(0, 22) as usize];
    let magnitude = std::hint::select_unpredictable(power < 0, divided, multiplied);
    if !exact {
        return wide_value_of(form, significand, exponent, gaps);
    }
    (f64::from_bits(magnitude.to_bits() | form.sign_bit), exact)
}

/// As [`value_of`] by Eisel–Lemire alone (cells of 17 or more digits are past Clinger's path).
#[inline(always)]
fn wide_value_of(form: &Form, significand: u64, exponent: i32, gaps: bool) -> (f64, bool) {
    if !form.valid {
        return (f64::NAN, form.gap & gaps);
    }
    match eisel_lemire(significand, power_of(form, exponent)) {
        Some(magnitude) => (f64::from_bits(magnitude.to_bits() | form.sign_bit), true),
        None => (0.0, false),
    }
}

/// `significand` × 10^`power` correctly rounded (round half to even), or None where 128 bits
/// of the power of five do not decide it (near a tie between two doubles), and for
/// subnormal and infinite results: the Eisel–Lemire algorithm (Lemire, "Number parsing at a
/// gigabyte per second", Software: Practice and Experience 51(8), 2021, sections 5–6).
/// The product of the significand, shifted to fill 64 bits, and the 128-bit 5^power keeps
/// the double's 53 bits, a rounding bit and a bit for the product's leading zero exactly
/// wherever the bits below them are not all ones.
fn eisel_lemire(significand: u64, power: i32) -> Option<f64> {
    use crate::powers_of_five::{LARGEST_POWER, POWERS_OF_FIVE, SMALLEST_POWER};
    if significand == 0 {
        return Some(0.0);
    }
    if !(SMALLEST_POWER..=LARGEST_POWER).contains(&power) {
        return None;
    }
    let leading_zeros = significand.leading_zeros();
    let normalized = significand << leading_zeros;
    let [five_high, five_low] = POWERS_OF_FIVE[(power - SMALLEST_POWER) as usize];
    let product = u128::from(normalized) * u128::from(five_high);
    let (mut high, mut low) = ((product >> 64) as u64, product as u64);
    // The 9 bits below the double's 53, its rounding bit and the leading-zero bit.
    const BELOW: u64 = u64::MAX >> 55;
    // Undecided on the high word: add the product with the power's low word.
    let undecided = high & BELOW == BELOW;
    if significand >= 100_000_000_000_000_000 {
        // 18 or 19 digits, as numpy's `%.18e` prints: a double's exact value cut short, whose
        // bits below the double's are all ones about as often as not. A branch on them would
        // be mispredicted half the time, so the sum is worked out always and kept by a mask.
        let next = ((u128::from(normalized) * u128::from(five_low)) >> 64) as u64;
        let (sum, carry) = low.overflowing_add(next);
        let keep = u64::from(undecided).wrapping_neg();
        low = (sum & keep) | (low & !keep);
        high += u64::from(carry) & keep;
    } else if undecided {
        // Up to 17 digits (shortest round trips, `%.17g`): seldom undecided, and the branch
        // is foreseen; the mask's longer path would cost more than it saves.
        let next = ((u128::from(normalized) * u128::from(five_low)) >> 64) as u64;
        let (sum, carry) = low.overflowing_add(next);
        low = sum;
        high += u64::from(carry);
    }
    // All ones below: the product may be under by one, and that one could cross a tie.
    // Exact (so safe) only where 5^power fits the 128 bits.
    if low == u64::MAX && !(-27..=55).contains(&power) {
        return None;
    }
    let upper_bit = (high >> 63) as i32;
    let mut mantissa = high >> (upper_bit + 9);
    // floor(log2(10^power)) + 63, by 217706 / 2^16 ≈ log2(10) (exact over the range).
    let binary_power = ((power * 217_706) >> 16) + 63;
    let mut biased_exponent = binary_power + upper_bit - leading_zeros as i32 + 1023;
    if biased_exponent <= 0 {
        return None;
    }
    // A tie is only possible where 5^power fits 64 bits; there it rounds to even.
    if low <= 1
        && (-4..=23).contains(&power)
        && mantissa & 3 == 1
        && mantissa << (upper_bit + 9) == high
    {
        mantissa &= !1;
    }
    mantissa += mantissa & 1;
    mantissa >>= 1;
    if mantissa >= 2 << 52 {
        mantissa = 1 << 52;
        biased_exponent += 1;
    }
    if biased_exponent >= 0x7FF {
        return None;
    }
    Some(f64::from_bits(
        (mantissa & !(1 << 52)) | (biased_exponent as u64) << 52,
    ))
}

/// The position of every `separator` and `\n` in `text` into `ends`, and of every `\n` into
/// `line_ends`, in order: 64 bytes at a time where the processor can pack the positions in
/// a register (AVX-512 VBMI2), else 32.
///
/// # Safety
/// The processor must have AVX2, BMI1 and BMI2.
#[cfg(target_arch = "x86_64")]
unsafe fn cell_ends(text: &[u8], separator: u8, ends: &mut Vec<u32>, line_ends: &mut Vec<u32>) {
    if std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512vbmi2")
    {
        // SAFETY: checked just above.
        unsafe { avx512::cell_ends(text, separator, ends, line_ends) }
    } else {
        // SAFETY: the caller's promise.
        unsafe { avx2::cell_ends(text, separator, ends, line_ends) }
    }
}

/// Empty the passes' position lists and size them for `text`.
fn clear_ends(text: &[u8], ends: &mut Vec<u32>, line_ends: &mut Vec<u32>) {
    ends.clear();
    ends.reserve(text.len() / 6 + 128);
    line_ends.clear();
    line_ends.reserve(text.len() / 64 + 128);
}

/// The cell ends of a block of `width` bytes (bit k for byte k) from where its separators and
/// line ends are. With `runs` (spaces separate) a space ends a cell only where it follows
/// neither a space nor a line end; `after_blank` says whether the byte before the block was
/// one, and is set for the next block.
#[inline(always)]
fn block_ends(
    is_separator: u64,
    is_newline: u64,
    runs: bool,
    after_blank: &mut u64,
    width: u32,
) -> u64 {
    if !runs {
        return is_separator | is_newline;
    }
    let blank = is_separator | is_newline;
    let previous_blank = blank << 1 | *after_blank;
    *after_blank = (blank >> (width - 1)) & 1;
    (is_separator & !previous_blank) | is_newline
}

/// The ends from byte `at` of `text` on, one byte at a time (the passes' last bytes);
/// `after_blank`: whether the byte before `at` is a space or a line end.
fn tail_ends(
    text: &[u8],
    at: usize,
    separator: u8,
    mut after_blank: bool,
    ends: &mut Vec<u32>,
    line_ends: &mut Vec<u32>,
) {
    for (k, &byte) in text[at..].iter().enumerate() {
        let is_separator = byte == separator && !(separator == b' ' && after_blank);
        if is_separator || byte == b'\n' {
            ends.push((at + k) as u32);
        }
        if byte == b'\n' {
            line_ends.push((at + k) as u32);
        }
        after_blank = byte == b' ' || byte == b'\n';
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{Shape, WideShape};
    use crate::text::POWERS_OF_TEN;
    use std::arch::x86_64::*;

    /// Eight cells of a row, side by side: where each starts and its length (in 32-bit lanes,
    /// from [`starts_and_lengths`]), each with 16 bytes readable from its start. Where each
    /// has up to 16 bytes, its shape is in the table and its value is Clinger's exact product
    /// or quotient (or, with `gaps`, it is a gap: NaN), the values are written to
    /// `targets[k]` at `row` and this is true; otherwise nothing is written and
    /// [`read_eight_wide`] or two at a time take these cells (working out the shapes not yet
    /// in the table, reading by Eisel–Lemire).
    ///
    /// Per cell it is what the reader of two at a time does: the same key and slot, the same
    /// digit sums, the same rounded operation.
    ///
    /// # Safety
    /// The processor must have AVX-512 F, BW, DQ and VL, and the caller be compiled for
    /// them (this is inlined into it, constants and all); `targets` holds 8 slots with room
    /// at `row`.
    #[inline(always)]
    pub(super) unsafe fn read_eight(
        shapes: &[Shape],
        text: &[u8],
        cells: (__m256i, __m256i),
        targets: &[*mut f64],
        row: usize,
        gaps: bool,
    ) -> bool {
        let Some(keys) = eight_keys(text, cells) else {
            return false;
        };
        let slots = eight_slots(&keys);
        let held = eight_held(shapes, &slots, &keys, gaps);
        if held.found != 0xFF {
            return false;
        }
        let Some(magnitudes) = eight_values(shapes, &slots, &keys, &held) else {
            return false;
        };
        write_eight(magnitudes, held.packed, held.gap, targets, row);
        true
    }

    /// [`read_eight`] of two batches of eight cells (a row's cells `k..k + 16`), each step
    /// taken for both before the next: the two chains of loads and operations then run side
    /// by side instead of one after the other. Writes all sixteen values or none.
    ///
    /// # Safety
    /// As for [`read_eight`]; `targets` holds 16 slots.
    #[inline(always)]
    pub(super) unsafe fn read_sixteen(
        shapes: &[Shape],
        text: &[u8],
        cells: [(__m256i, __m256i); 2],
        targets: &[*mut f64],
        row: usize,
        gaps: bool,
    ) -> bool {
        let (Some(first), Some(second)) = (eight_keys(text, cells[0]), eight_keys(text, cells[1]))
        else {
            return false;
        };
        let slots = [eight_slots(&first), eight_slots(&second)];
        let held = [
            eight_held(shapes, &slots[0], &first, gaps),
            eight_held(shapes, &slots[1], &second, gaps),
        ];
        if held[0].found & held[1].found != 0xFF {
            return false;
        }
        let (Some(first_values), Some(second_values)) = (
            eight_values(shapes, &slots[0], &first, &held[0]),
            eight_values(shapes, &slots[1], &second, &held[1]),
        ) else {
            return false;
        };
        write_eight(first_values, held[0].packed, held[0].gap, targets, row);
        write_eight(
            second_values,
            held[1].packed,
            held[1].gap,
            &targets[8..],
            row,
        );
        true
    }

    // The helpers below are functions, not closures: a closure does not take the target
    // features of the function it is inlined into, so where the crate is built without
    // AVX-512 (a portable build) its intrinsics would be calls. Inlined, they are not.

    /// The 16 bytes from each of four cells' starts, a cell to each 128-bit lane.
    ///
    /// # Safety
    /// 16 bytes readable from each start.
    #[inline(always)]
    unsafe fn four_cells(text: &[u8], starts: &[u32]) -> __m512i {
        let load = |k: usize| text.as_ptr().add(starts[k] as usize) as *const __m128i;
        let low = _mm512_castsi128_si512(_mm_loadu_si128(load(0)));
        let low = _mm512_inserti32x4::<1>(low, _mm_loadu_si128(load(1)));
        let low = _mm512_inserti32x4::<2>(low, _mm_loadu_si128(load(2)));
        _mm512_inserti32x4::<3>(low, _mm_loadu_si128(load(3)))
    }

    /// 32 bytes from `low` and from `high`, one to each half of a register.
    ///
    /// # Safety
    /// 32 bytes readable from each.
    #[inline(always)]
    unsafe fn halves_from(low: *const u8, high: *const u8) -> __m512i {
        _mm512_inserti64x4::<1>(
            _mm512_castsi256_si512(_mm256_loadu_si256(low as *const __m256i)),
            _mm256_loadu_si256(high as *const __m256i),
        )
    }

    /// Each 32-bit lane's four digit bytes weighed into a number (as 1000, 100, 10, 1).
    #[inline(always)]
    unsafe fn quadruples(digits: __m512i) -> __m512i {
        _mm512_madd_epi16(
            _mm512_maddubs_epi16(digits, _mm512_set1_epi16(0x010A)),
            _mm512_set1_epi32(0x0001_0064),
        )
    }

    /// Eight cells' keys (the bytes that are not digits, two words each), lengths and digits.
    struct EightKeys {
        lows: __m512i,
        highs: __m512i,
        lengths: __m512i,
        /// Each cell's digits (less b'0'; other bytes 0), cells 0–3 and 4–7, a cell to a
        /// 128-bit lane.
        digits: [__m512i; 2],
    }

    /// The keys of eight cells of up to 16 bytes each, or None where one is longer.
    #[inline(always)]
    unsafe fn eight_keys(text: &[u8], (begins, lengths): (__m256i, __m256i)) -> Option<EightKeys> {
        if _mm256_cmpgt_epu32_mask(lengths, _mm256_set1_epi32(16)) != 0 {
            return None;
        }
        let mut starts = [0u32; 8];
        _mm256_storeu_si256(starts.as_mut_ptr() as *mut __m256i, begins);
        // Cells 0–3 and 4–7, a cell in each 128-bit lane.
        // SAFETY: 16 bytes are readable from every start (the caller's promise).
        let bytes = [
            four_cells(text, &starts[..4]),
            four_cells(text, &starts[4..]),
        ];
        // Each lane's cell length in every byte of the lane.
        let length_bytes =
            _mm512_castsi256_si512(_mm256_mullo_epi32(lengths, _mm256_set1_epi32(0x0101_0101)));
        let lane_lengths = [
            _mm512_permutexvar_epi32(
                _mm512_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3),
                length_bytes,
            ),
            _mm512_permutexvar_epi32(
                _mm512_setr_epi32(4, 4, 4, 4, 5, 5, 5, 5, 6, 6, 6, 6, 7, 7, 7, 7),
                length_bytes,
            ),
        ];
        let byte_in_lane = _mm512_set4_epi32(0x0F0E_0D0C, 0x0B0A_0908, 0x0706_0504, 0x0302_0100);
        let mut keys = [_mm512_setzero_si512(); 2];
        let mut digits = [_mm512_setzero_si512(); 2];
        for half in 0..2 {
            let digit_values = _mm512_sub_epi8(bytes[half], _mm512_set1_epi8(b'0' as i8));
            let is_digit = _mm512_cmple_epu8_mask(digit_values, _mm512_set1_epi8(9));
            let inside = _mm512_cmplt_epu8_mask(byte_in_lane, lane_lengths[half]);
            // The key: every byte that is not a digit, less b'0', within the cell.
            keys[half] = _mm512_maskz_mov_epi8(!is_digit & inside, digit_values);
            digits[half] = _mm512_maskz_mov_epi8(is_digit, digit_values);
        }
        let even = _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14);
        let odd = _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15);
        Some(EightKeys {
            lows: _mm512_permutex2var_epi64(keys[0], even, keys[1]),
            highs: _mm512_permutex2var_epi64(keys[0], odd, keys[1]),
            lengths: _mm512_cvtepu32_epi64(lengths),
            digits,
        })
    }

    /// `slot_of` of eight keys.
    #[inline(always)]
    unsafe fn eight_slots(keys: &EightKeys) -> [u64; 8] {
        let mixed = _mm512_xor_si512(
            _mm512_xor_si512(keys.lows, _mm512_rol_epi64::<23>(keys.highs)),
            keys.lengths,
        );
        let slots = _mm512_srli_epi64::<54>(_mm512_mullo_epi64(
            mixed,
            _mm512_set1_epi64(0x9E37_79B9_7F4A_7C15u64 as i64),
        ));
        let mut slot_of_cell = [0u64; 8];
        _mm512_storeu_si512(slot_of_cell.as_mut_ptr() as *mut __m512i, slots);
        slot_of_cell
    }

    /// What the table holds at eight cells' slots.
    struct EightHeld {
        /// The cells whose shape is held and is a number (or a gap, where gaps are allowed).
        found: __mmask8,
        /// The shapes' packed forms.
        packed: __m512i,
        gap: __mmask8,
    }

    /// The shapes held at eight cells' slots compared with the cells' keys and lengths.
    #[inline(always)]
    unsafe fn eight_held(
        shapes: &[Shape],
        slots: &[u64; 8],
        keys: &EightKeys,
        gaps: bool,
    ) -> EightHeld {
        // SAFETY: every slot is below SHAPE_SLOTS, the table's length.
        let slot = |k: usize| shapes.as_ptr().add(slots[k] as usize) as *const u8;
        // Each slot's first 32 bytes (low, high, length, packed), two slots to a register
        // (cells k and k + 2), then the fields of pairs of cells side by side within lanes
        // and the lanes gathered in the cells' order.
        let (h0, h1, h4, h5) = (
            halves_from(slot(0), slot(2)),
            halves_from(slot(1), slot(3)),
            halves_from(slot(4), slot(6)),
            halves_from(slot(5), slot(7)),
        );
        // Lanes [low, length] and [high, packed] of cells (0, 1), (2, 3); then (4, 5), (6, 7).
        let (first_low, first_high) =
            (_mm512_unpacklo_epi64(h0, h1), _mm512_unpackhi_epi64(h0, h1));
        let (last_low, last_high) = (_mm512_unpacklo_epi64(h4, h5), _mm512_unpackhi_epi64(h4, h5));
        let held_lows = _mm512_shuffle_i64x2::<0b10_00_10_00>(first_low, last_low);
        let held_highs = _mm512_shuffle_i64x2::<0b10_00_10_00>(first_high, last_high);
        let packed = _mm512_shuffle_i64x2::<0b11_01_11_01>(first_high, last_high);
        let held_lengths =
            _mm512_and_si512(_mm512_srli_epi64::<16>(packed), _mm512_set1_epi64(0xFF));
        let plain = _mm512_test_epi64_mask(packed, _mm512_set1_epi64(1 << 9));
        let gap = if gaps {
            _mm512_test_epi64_mask(packed, _mm512_set1_epi64(1 << 10))
        } else {
            0
        };
        let found = _mm512_cmpeq_epi64_mask(held_lows, keys.lows)
            & _mm512_cmpeq_epi64_mask(held_highs, keys.highs)
            & _mm512_cmpeq_epi64_mask(held_lengths, keys.lengths)
            & (plain | gap);
        EightHeld { found, packed, gap }
    }

    /// The magnitudes of eight cells whose shapes are all held, where each is Clinger's
    /// exact product or quotient; else None.
    #[inline(always)]
    unsafe fn eight_values(
        shapes: &[Shape],
        slots: &[u64; 8],
        keys: &EightKeys,
        held: &EightHeld,
    ) -> Option<__m512i> {
        // SAFETY: every slot is below SHAPE_SLOTS, the table's length.
        let slot = |k: usize| shapes.as_ptr().add(slots[k] as usize) as *const u8;
        // Each lane's shuffles, from its cell's shape: the significand's and the exponent's
        // side by side in the table, 32 bytes read at once for each cell.
        // SAFETY: a slot of the table and its second 32 bytes.
        let firsts_of_pairs = _mm512_setr_epi64(0, 1, 4, 5, 8, 9, 12, 13);
        let seconds_of_pairs = _mm512_setr_epi64(2, 3, 6, 7, 10, 11, 14, 15);
        let (two_0, two_2, two_4, two_6) = (
            halves_from(slot(0).add(32), slot(1).add(32)),
            halves_from(slot(2).add(32), slot(3).add(32)),
            halves_from(slot(4).add(32), slot(5).add(32)),
            halves_from(slot(6).add(32), slot(7).add(32)),
        );
        let shuffles = [
            [
                _mm512_permutex2var_epi64(two_0, firsts_of_pairs, two_2),
                _mm512_permutex2var_epi64(two_0, seconds_of_pairs, two_2),
            ],
            [
                _mm512_permutex2var_epi64(two_4, firsts_of_pairs, two_6),
                _mm512_permutex2var_epi64(two_4, seconds_of_pairs, two_6),
            ],
        ];
        let ten_thousands = _mm512_set1_epi32(0x0001_2710);
        let mut combined = [_mm512_setzero_si512(); 2];
        for half in 0..2 {
            let significand = _mm512_shuffle_epi8(keys.digits[half], shuffles[half][0]);
            let exponent = _mm512_shuffle_epi8(keys.digits[half], shuffles[half][1]);
            // Per lane: [significand's high 8, low 8, exponent's high 8, low 8] digits.
            let halves = _mm512_madd_epi16(
                _mm512_packus_epi32(quadruples(significand), quadruples(exponent)),
                ten_thousands,
            );
            combined[half] = _mm512_add_epi64(
                _mm512_mul_epu32(halves, _mm512_set1_epi64(100_000_000)),
                _mm512_srli_epi64::<32>(halves),
            );
        }
        let even = _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14);
        let odd = _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15);
        let significands = _mm512_permutex2var_epi64(combined[0], even, combined[1]);
        // The exponent's high eight digits are zero (it has at most three).
        let exponents = _mm512_permutex2var_epi64(combined[0], odd, combined[1]);
        // `power_of` and `value_of`, eight at a time.
        let power = powers_of(exponents, held.packed);
        let exact = _mm512_cmple_epu64_mask(significands, _mm512_set1_epi64(1 << 53))
            & _mm512_cmple_epu64_mask(
                _mm512_add_epi64(power, _mm512_set1_epi64(22)),
                _mm512_set1_epi64(44),
            );
        if exact != 0xFF {
            return None;
        }
        // 10^|power| from the 23 exact powers held in three registers.
        let index = _mm512_min_epu64(_mm512_abs_epi64(power), _mm512_set1_epi64(22));
        let table = POWERS_OF_TEN.as_ptr();
        let powers = _mm512_mask_permutexvar_pd(
            _mm512_permutex2var_pd(_mm512_loadu_pd(table), index, _mm512_loadu_pd(table.add(8))),
            _mm512_cmpge_epu64_mask(index, _mm512_set1_epi64(16)),
            index,
            // SAFETY: the seven powers 10^16 to 10^22; the mask reads no further.
            _mm512_maskz_loadu_pd(0x7F, table.add(16)),
        );
        let digits = _mm512_cvtepu64_pd(significands);
        let magnitude = _mm512_mask_blend_pd(
            _mm512_cmplt_epi64_mask(power, _mm512_setzero_si512()),
            _mm512_mul_pd(digits, powers),
            _mm512_div_pd(digits, powers),
        );
        Some(_mm512_castpd_si512(magnitude))
    }

    /// Where each of eight cells starts (after the end before it; the first at `begin`) and
    /// its length, from its end (`ends`: 8 of them), the last one's `last_short` bytes
    /// shorter (a carriage return before the line end); for [`read_eight`] and
    /// [`read_eight_wide`], which take the same eight cells in turn.
    #[inline(always)]
    pub(super) unsafe fn starts_and_lengths(
        begin: usize,
        ends: &[u32],
        last_short: u32,
    ) -> (__m256i, __m256i) {
        let cell_ends = _mm256_loadu_si256(ends[..8].as_ptr() as *const __m256i);
        let before = _mm256_alignr_epi32::<7>(cell_ends, _mm256_set1_epi32(begin as i32 - 1));
        let begins = _mm256_add_epi32(before, _mm256_set1_epi32(1));
        let shorter = _mm256_maskz_set1_epi32(0b1000_0000, last_short as i32);
        (
            begins,
            _mm256_sub_epi32(_mm256_sub_epi32(cell_ends, begins), shorter),
        )
    }

    /// [`super::power_of`] in each lane: of the exponents' digits and the packed forms.
    #[inline(always)]
    unsafe fn powers_of(exponents: __m512i, packed: __m512i) -> __m512i {
        let exponent_negative = _mm512_sub_epi64(
            _mm512_setzero_si512(),
            _mm512_and_si512(_mm512_srli_epi64::<8>(packed), _mm512_set1_epi64(1)),
        );
        let fraction_digits = _mm512_and_si512(packed, _mm512_set1_epi64(0xFF));
        _mm512_sub_epi64(
            _mm512_sub_epi64(
                _mm512_xor_si512(exponents, exponent_negative),
                exponent_negative,
            ),
            fraction_digits,
        )
    }

    /// Eight values to `targets[k]` at `row`: the magnitudes' bits with the packed forms'
    /// signs, NaN in the lanes of `nan`.
    #[inline(always)]
    unsafe fn write_eight(
        magnitudes: __m512i,
        packed: __m512i,
        nan: __mmask8,
        targets: &[*mut f64],
        row: usize,
    ) {
        let values = _mm512_mask_mov_epi64(
            _mm512_or_si512(
                magnitudes,
                _mm512_and_si512(packed, _mm512_set1_epi64(i64::MIN)),
            ),
            nan,
            _mm512_set1_epi64(f64::NAN.to_bits() as i64),
        );
        let mut out = [0f64; 8];
        _mm512_storeu_si512(out.as_mut_ptr() as *mut __m512i, values);
        for (target, value) in targets[..8].iter().zip(out) {
            // SAFETY: the caller's slots.
            target.add(row).write(value);
        }
    }

    /// Two cells of up to 32 bytes (start, length) with 32 bytes readable from each start,
    /// one to each half of a register: what the reader of wide cells does for each, the
    /// values written to the slots; whether both were read exactly.
    ///
    /// # Safety
    /// As for [`read_eight`]; the slots are the caller's.
    #[inline(always)]
    pub(super) unsafe fn read_two_wide(
        shapes: &mut [WideShape],
        text: &[u8],
        cells: [(usize, u32); 2],
        slots: [*mut f64; 2],
        gaps: bool,
    ) -> bool {
        let Some((halves, found, zeros)) = two_wide_digits(shapes, text, cells) else {
            // Two shapes in one slot: the second has taken it; one cell at a time.
            return super::avx2::read_wide(shapes, text, cells[0], slots[0], gaps)
                & super::avx2::read_wide(shapes, text, cells[1], slots[1], gaps);
        };
        #[cfg(test)]
        super::tests::TWO_WIDE_READ.with(|count| count.set(count.get() + 1));
        let mut words = [0u64; 8];
        _mm512_storeu_si512(words.as_mut_ptr() as *mut __m512i, halves);
        let mut exact = zeros;
        // A row's odd last cell comes as both cells of the pair: its value is worked out once.
        let distinct = if cells[0] == cells[1] { 1 } else { 2 };
        for (k, slot) in found.into_iter().enumerate().take(distinct) {
            let (low, high) = (words[4 * k], words[4 * k + 2]);
            let significand = super::wide_significand(low, high);
            let (value, read) =
                super::wide_value_of(&shapes[slot].form, significand, (high >> 32) as i32, gaps);
            slots[k].write(value);
            exact &= read;
        }
        exact
    }

    /// The digit sums of two cells of up to 32 bytes (start, length; 32 bytes readable
    /// from each start), one to each 256-bit half as in `read_wide` (64-bit words 0 and 2
    /// of a half: its low and high word), the slots of their shapes (worked out where they
    /// are not yet), and whether the digits past the 19 a u64 holds are zeros; None where
    /// the two shapes share a slot (the second has taken it).
    #[inline(always)]
    unsafe fn two_wide_digits(
        shapes: &mut [WideShape],
        text: &[u8],
        cells: [(usize, u32); 2],
    ) -> Option<(__m512i, [usize; 2], bool)> {
        let two = two_wide_keys(text, cells);
        let found = two_wide_lookup(shapes, &two, [cells[0].1, cells[1].1])?;
        let (halves, zeros) = two_wide_sums(shapes, &two, found);
        Some((halves, found, zeros))
    }

    /// Two wide cells in one register, a cell to each 256-bit half: their bytes less b'0',
    /// which are digits, and their keys (as [`WideShape::key`]).
    struct TwoWide {
        digit_values: __m512i,
        is_digit: __mmask64,
        key: __m512i,
    }

    /// The bytes and keys of two cells (start, length) with 32 bytes readable from each start.
    #[inline(always)]
    unsafe fn two_wide_keys(text: &[u8], cells: [(usize, u32); 2]) -> TwoWide {
        let bytes = halves_from(text.as_ptr().add(cells[0].0), text.as_ptr().add(cells[1].0));
        let digit_values = _mm512_sub_epi8(bytes, _mm512_set1_epi8(b'0' as i8));
        let is_digit = _mm512_cmple_epu8_mask(digit_values, _mm512_set1_epi8(9));
        // A length over 32 (a cell not read) stays in the key, as in `read_wide`.
        let within = |length: u32| (u64::MAX >> 32) >> (32 - length.min(32));
        let inside = within(cells[0].1) | within(cells[1].1) << 32;
        // Bytes past each cell's end zeroed.
        let key = _mm512_maskz_mov_epi8(!is_digit & inside, digit_values);
        TwoWide {
            digit_values,
            is_digit,
            key,
        }
    }

    /// Each key folded to 16 bytes (its halves' xor), in both 128-bit lanes of its half.
    #[inline(always)]
    unsafe fn folded_keys(two: &TwoWide) -> __m512i {
        _mm512_xor_si512(
            two.key,
            _mm512_shuffle_i64x2::<0b10_11_00_01>(two.key, two.key),
        )
    }

    /// The slots of two cells' shapes (of `lengths`), worked out where they are not yet;
    /// None where the two share a slot (the second has taken it).
    #[inline(always)]
    unsafe fn two_wide_lookup(
        shapes: &mut [WideShape],
        two: &TwoWide,
        lengths: [u32; 2],
    ) -> Option<[usize; 2]> {
        let mut words = [0u64; 8];
        _mm512_storeu_si512(words.as_mut_ptr() as *mut __m512i, folded_keys(two));
        let keys = [
            _mm512_castsi512_si256(two.key),
            _mm512_extracti64x4_epi64::<1>(two.key),
        ];
        let found: [usize; 2] = std::array::from_fn(|k| {
            let folded = (words[4 * k], words[4 * k + 1]);
            super::avx2::wide_lookup(shapes, keys[k], folded, lengths[k])
        });
        let keys_differ = _mm256_xor_si256(keys[0], keys[1]);
        if found[0] == found[1]
            && (lengths[0] != lengths[1] || _mm256_testz_si256(keys_differ, keys_differ) == 0)
        {
            return None;
        }
        Some(found)
    }

    /// The digit sums of two cells whose shapes are in slots `found`, as in
    /// [`two_wide_digits`], and whether their digits past the 19 a u64 holds are zeros.
    #[inline(always)]
    unsafe fn two_wide_sums(
        shapes: &[WideShape],
        two: &TwoWide,
        found: [usize; 2],
    ) -> (__m512i, bool) {
        let (a, b) = (&shapes[found[0]], &shapes[found[1]]);
        let digits = _mm512_maskz_mov_epi8(two.is_digit, two.digit_values);
        // Each half sees its cell's first 16 bytes in both its lanes, then its last 16.
        let first = _mm512_shuffle_i64x2::<0b10_10_00_00>(digits, digits);
        let second = _mm512_shuffle_i64x2::<0b11_11_01_01>(digits, digits);
        // A field of each shape, 32 bytes, one to each half.
        let (from_first, from_second) = (
            halves_from(a.from_first.as_ptr().cast(), b.from_first.as_ptr().cast()),
            halves_from(a.from_second.as_ptr().cast(), b.from_second.as_ptr().cast()),
        );
        let arranged = _mm512_or_si512(
            _mm512_shuffle_epi8(first, from_first),
            _mm512_shuffle_epi8(second, from_second),
        );
        let ten_thousands = _mm512_set1_epi32(0x0001_2710);
        let sums = quadruples(arranged);
        let halves = _mm512_madd_epi16(_mm512_packus_epi32(sums, sums), ten_thousands);
        // Digits past the 19 a u64 holds must be zeros.
        let nonzero =
            _mm512_test_epi8_mask(digits, halves_from(a.zeros.as_ptr(), b.zeros.as_ptr()));
        (halves, nonzero == 0)
    }

    /// Of four registers of two cells' words each (64-bit words 0 and 4 of register p
    /// belong to cells 2p and 2p + 1), words `at` and `at + 4` in the cells' order.
    #[inline(always)]
    unsafe fn words_in_order<const AT: i64>(pairs: &[__m512i; 4]) -> __m512i {
        let index = _mm512_setr_epi64(AT, AT + 4, AT + 8, AT + 12, 0, 0, 0, 0);
        let first = _mm512_permutex2var_epi64(pairs[0], index, pairs[1]);
        let last = _mm512_permutex2var_epi64(pairs[2], index, pairs[3]);
        _mm512_shuffle_i64x2::<0b01_00_01_00>(first, last)
    }

    /// [`super::wide_slot_of`] in each lane: of the folded keys' words and the lengths.
    #[inline(always)]
    pub(super) unsafe fn wide_slots_eight(
        lows: __m512i,
        highs: __m512i,
        lengths: __m512i,
    ) -> __m512i {
        let mixed = _mm512_xor_si512(
            _mm512_xor_si512(lows, _mm512_rol_epi64::<29>(highs)),
            lengths,
        );
        _mm512_srli_epi64::<55>(_mm512_mullo_epi64(
            mixed,
            _mm512_set1_epi64(0x9E37_79B9_7F4A_7C15u64 as i64),
        ))
    }

    /// The slots of eight cells' shapes (keys in `pairs`, two to a register; `lengths` one
    /// to a 64-bit lane) and their packed forms, where every one is in the table: the slots
    /// hashed side by side, the held keys compared four 64-bit words to a cell, the held
    /// lengths taken from the packed forms; None where any is missing.
    #[inline(always)]
    unsafe fn eight_wide_found(
        shapes: &[WideShape],
        pairs: &[TwoWide; 4],
        lengths: __m512i,
    ) -> Option<([usize; 8], __m512i)> {
        let folded = std::array::from_fn(|p| folded_keys(&pairs[p]));
        let slots = wide_slots_eight(
            words_in_order::<0>(&folded),
            words_in_order::<1>(&folded),
            lengths,
        );
        let mut found = [0u64; 8];
        _mm512_storeu_si512(found.as_mut_ptr() as *mut __m512i, slots);
        let found = found.map(|slot| slot as usize);
        let mut missing = 0;
        for (p, two) in pairs.iter().enumerate() {
            let key = |k: usize| shapes[found[k]].key.as_ptr() as *const __m256i;
            let held = _mm512_inserti64x4::<1>(
                _mm512_castsi256_si512(_mm256_load_si256(key(2 * p))),
                _mm256_load_si256(key(2 * p + 1)),
            );
            missing |= _mm512_cmpneq_epi64_mask(held, two.key);
        }
        // Each its own load: a gather waits longer (0.98 of the time with one, in one
        // process by turns).
        let packed_of = |k: usize| shapes[found[k]].packed as i64;
        let packed = _mm512_setr_epi64(
            packed_of(0),
            packed_of(1),
            packed_of(2),
            packed_of(3),
            packed_of(4),
            packed_of(5),
            packed_of(6),
            packed_of(7),
        );
        let held_lengths =
            _mm512_and_si512(_mm512_srli_epi64::<16>(packed), _mm512_set1_epi64(0xFF));
        missing |= _mm512_cmpneq_epi64_mask(held_lengths, lengths);
        (missing == 0).then_some((found, packed))
    }

    /// Eight cells of up to 32 bytes (starts and lengths as for [`read_eight`]; 32 bytes
    /// readable from each start), at least one past 16: where each is read exactly as [`read_two_wide`] reads it (the same
    /// shapes and digit sums, then Eisel–Lemire eight at a time), the values are written to
    /// `targets[k]` at `row` and this is true; otherwise nothing is written.
    ///
    /// # Safety
    /// As for [`read_eight`], and the processor must have AVX-512 CD.
    #[inline(always)]
    pub(super) unsafe fn read_eight_wide(
        shapes: &mut [WideShape],
        text: &[u8],
        (begins, lengths): (__m256i, __m256i),
        targets: &[*mut f64],
        row: usize,
        gaps: bool,
    ) -> bool {
        if _mm256_cmpgt_epu32_mask(lengths, _mm256_set1_epi32(32)) != 0
            || _mm256_cmpgt_epu32_mask(lengths, _mm256_set1_epi32(16)) == 0
        {
            return false;
        }
        let (mut starts, mut cell_lengths) = ([0u32; 8], [0u32; 8]);
        _mm256_storeu_si256(starts.as_mut_ptr() as *mut __m256i, begins);
        _mm256_storeu_si256(cell_lengths.as_mut_ptr() as *mut __m256i, lengths);
        let cells: [(usize, u32); 8] =
            std::array::from_fn(|k| (starts[k] as usize, cell_lengths[k]));
        let lengths = _mm512_cvtepu32_epi64(lengths);
        let pairs: [TwoWide; 4] =
            std::array::from_fn(|p| two_wide_keys(text, [cells[2 * p], cells[2 * p + 1]]));
        let mut halves = [_mm512_setzero_si512(); 4];
        let mut zeros = true;
        let packed = if let Some((found, packed)) = eight_wide_found(shapes, &pairs, lengths) {
            for (p, two) in pairs.iter().enumerate() {
                let pair_zeros;
                (halves[p], pair_zeros) =
                    two_wide_sums(shapes, two, [found[2 * p], found[2 * p + 1]]);
                zeros &= pair_zeros;
            }
            packed
        } else {
            let mut packed = [0u64; 8];
            // Shapes not yet in the table (worked out pair by pair: a pair's shapes are used
            // before the next pair may take their slots).
            for (p, two) in pairs.iter().enumerate() {
                let lengths = [cells[2 * p].1, cells[2 * p + 1].1];
                let Some(found) = two_wide_lookup(shapes, two, lengths) else {
                    return false;
                };
                let pair_zeros;
                (halves[p], pair_zeros) = two_wide_sums(shapes, two, found);
                zeros &= pair_zeros;
                packed[2 * p] = shapes[found[0]].packed;
                packed[2 * p + 1] = shapes[found[1]].packed;
            }
            _mm512_loadu_si512(packed.as_ptr() as *const __m512i)
        };
        if !zeros {
            return false;
        }
        // Each pair's words: a cell's low word in 64-bit lane 0 or 4, its high in 2 or 6.
        let lows = words_in_order::<0>(&halves);
        let highs = words_in_order::<2>(&halves);
        // `wide_significand`, eight at a time (the high word's low half holds at most three
        // digits: the product stays below 10^19).
        let low_halves = _mm512_and_si512(lows, _mm512_set1_epi64(0xFFFF_FFFF));
        let significands = _mm512_add_epi64(
            _mm512_add_epi64(
                _mm512_mullo_epi64(
                    _mm512_and_si512(highs, _mm512_set1_epi64(0xFFFF_FFFF)),
                    _mm512_set1_epi64(10_000_000_000_000_000),
                ),
                _mm512_mul_epu32(low_halves, _mm512_set1_epi64(100_000_000)),
            ),
            _mm512_srli_epi64::<32>(lows),
        );
        let exponents = _mm512_srli_epi64::<32>(highs);
        let power = powers_of(exponents, packed);
        let (magnitudes, read) = eisel_lemire_eight(significands, power);
        // `wide_value_of`: a shape not a plain number is NaN, read where it is a gap.
        let plain = _mm512_test_epi64_mask(packed, _mm512_set1_epi64(1 << 9));
        let gap = if gaps {
            _mm512_test_epi64_mask(packed, _mm512_set1_epi64(1 << 10))
        } else {
            0
        };
        if (plain & read) | (!plain & gap) != 0xFF {
            return false;
        }
        #[cfg(test)]
        super::tests::EIGHT_WIDE_READ.with(|count| count.set(count.get() + 1));
        write_eight(magnitudes, packed, !plain, targets, row);
        true
    }

    /// The high and low words of each lane's 128-bit product `a × b`, from four 32 × 32-bit
    /// products.
    #[inline(always)]
    unsafe fn product_words(a: __m512i, b: __m512i) -> (__m512i, __m512i) {
        let low_half = _mm512_set1_epi64(0xFFFF_FFFF);
        let (a_high, b_high) = (_mm512_srli_epi64::<32>(a), _mm512_srli_epi64::<32>(b));
        let low_low = _mm512_mul_epu32(a, b);
        let low_high = _mm512_mul_epu32(a, b_high);
        let high_low = _mm512_mul_epu32(a_high, b);
        let high_high = _mm512_mul_epu32(a_high, b_high);
        // Bits 32–95, below 2^34: no carry is lost.
        let middle = _mm512_add_epi64(
            _mm512_add_epi64(
                _mm512_srli_epi64::<32>(low_low),
                _mm512_and_si512(low_high, low_half),
            ),
            _mm512_and_si512(high_low, low_half),
        );
        let low = _mm512_or_si512(
            _mm512_and_si512(low_low, low_half),
            _mm512_slli_epi64::<32>(middle),
        );
        let high = _mm512_add_epi64(
            _mm512_add_epi64(high_high, _mm512_srli_epi64::<32>(low_high)),
            _mm512_add_epi64(
                _mm512_srli_epi64::<32>(high_low),
                _mm512_srli_epi64::<32>(middle),
            ),
        );
        (high, low)
    }

    /// The lanes whose power is within `low..=high`.
    #[inline(always)]
    unsafe fn within(powers: __m512i, low: i32, high: i32) -> __mmask8 {
        _mm512_cmpge_epi64_mask(powers, _mm512_set1_epi64(i64::from(low)))
            & _mm512_cmple_epi64_mask(powers, _mm512_set1_epi64(i64::from(high)))
    }

    /// Each lane's word `index` (0 to 31) of `words`, from four registers.
    #[inline(always)]
    unsafe fn picked(words: &[i64; 32], index: __m512i) -> __m512i {
        let at = |k: usize| words.as_ptr().add(8 * k) as *const __m512i;
        _mm512_mask_blend_epi64(
            _mm512_test_epi64_mask(index, _mm512_set1_epi64(16)),
            _mm512_permutex2var_epi64(_mm512_loadu_si512(at(0)), index, _mm512_loadu_si512(at(1))),
            _mm512_permutex2var_epi64(_mm512_loadu_si512(at(2)), index, _mm512_loadu_si512(at(3))),
        )
    }

    /// The first of the 32 powers q whose 5^q [`eisel_lemire_eight`] picks from registers:
    /// numbers printed with 17 to 19 digits and decimal exponents from about -18 to 13.
    pub(super) const WINDOW_FIRST_POWER: i32 = -36;

    /// 5^q's high words and low words for the 32 powers from [`WINDOW_FIRST_POWER`].
    static WINDOW_OF_FIVE: [[i64; 32]; 2] = {
        use crate::powers_of_five::{POWERS_OF_FIVE, SMALLEST_POWER};
        let mut window = [[0i64; 32]; 2];
        let mut k = 0;
        while k < 32 {
            let [high, low] = POWERS_OF_FIVE[(WINDOW_FIRST_POWER - SMALLEST_POWER) as usize + k];
            window[0][k] = high as i64;
            window[1][k] = low as i64;
            k += 1;
        }
        window
    };

    /// [`super::eisel_lemire`] in each lane: the lanes' doubles' bits (of `significands` ×
    /// 10^`powers`, correctly rounded), and the mask of the lanes read (where the scalar
    /// function gives Some; the other lanes' bits mean nothing). Branch for branch the
    /// scalar function, each branch a mask.
    ///
    /// # Safety
    /// The processor must have AVX-512 F, DQ and CD, and the caller be compiled for them.
    #[inline(always)]
    pub(super) unsafe fn eisel_lemire_eight(
        significands: __m512i,
        powers: __m512i,
    ) -> (__m512i, __mmask8) {
        use crate::powers_of_five::{LARGEST_POWER, POWERS_OF_FIVE, SMALLEST_POWER};
        let one = _mm512_set1_epi64(1);
        let zero = _mm512_cmpeq_epi64_mask(significands, _mm512_setzero_si512());
        let in_table = within(powers, SMALLEST_POWER, LARGEST_POWER);
        let leading_zeros = _mm512_lzcnt_epi64(significands);
        let normalized = _mm512_sllv_epi64(significands, leading_zeros);
        // Word 2i is 5^q's high word and 2i + 1 its low, i = q - SMALLEST_POWER (a power
        // outside the table reads row 0: its lane is not read).
        let row = _mm512_maskz_sub_epi64(
            in_table,
            powers,
            _mm512_set1_epi64(i64::from(SMALLEST_POWER)),
        );
        let table = POWERS_OF_FIVE.as_ptr() as *const i64;
        let word = _mm512_slli_epi64::<1>(row);
        // Where every lane's power is within the window (the powers most numbers are printed
        // with), its words are picked from registers: a gather waits longer.
        let windowed = within(powers, WINDOW_FIRST_POWER, WINDOW_FIRST_POWER + 31) == 0xFF;
        let in_window = _mm512_sub_epi64(powers, _mm512_set1_epi64(i64::from(WINDOW_FIRST_POWER)));
        let five_high = if windowed {
            picked(&WINDOW_OF_FIVE[0], in_window)
        } else {
            _mm512_i64gather_epi64::<8>(word, table)
        };
        let (mut high, mut low) = product_words(normalized, five_high);
        // Undecided on the high word: add the product with the power's low word. Seldom for
        // up to 17 digits; for 19 (numpy's `%.18e`) in about half the lanes.
        let below = _mm512_set1_epi64((u64::MAX >> 55) as i64);
        let undecided = _mm512_cmpeq_epi64_mask(_mm512_and_si512(high, below), below);
        if undecided != 0 {
            let five_low = if windowed {
                picked(&WINDOW_OF_FIVE[1], in_window)
            } else {
                _mm512_i64gather_epi64::<8>(_mm512_add_epi64(word, one), table)
            };
            let next = product_words(normalized, five_low).0;
            let sum = _mm512_add_epi64(low, next);
            let carry = _mm512_cmplt_epu64_mask(sum, low);
            low = _mm512_mask_mov_epi64(low, undecided, sum);
            high = _mm512_mask_add_epi64(high, undecided & carry, high, one);
        }
        let unsure = _mm512_cmpeq_epi64_mask(low, _mm512_set1_epi64(-1)) & !within(powers, -27, 55);
        let upper_bit = _mm512_srli_epi64::<63>(high);
        let shift = _mm512_add_epi64(upper_bit, _mm512_set1_epi64(9));
        let mut mantissa = _mm512_srlv_epi64(high, shift);
        // floor(log2(10^power)) + 63 (the powers fit 32 bits: a signed 32 × 32-bit product).
        let binary_power = _mm512_add_epi64(
            _mm512_srai_epi64::<16>(_mm512_mul_epi32(powers, _mm512_set1_epi64(217_706))),
            _mm512_set1_epi64(63),
        );
        let mut biased_exponent = _mm512_add_epi64(
            _mm512_sub_epi64(_mm512_add_epi64(binary_power, upper_bit), leading_zeros),
            _mm512_set1_epi64(1023),
        );
        let subnormal = _mm512_cmple_epi64_mask(biased_exponent, _mm512_setzero_si512());
        let tie = _mm512_cmple_epu64_mask(low, one)
            & within(powers, -4, 23)
            & _mm512_cmpeq_epi64_mask(_mm512_and_si512(mantissa, _mm512_set1_epi64(3)), one)
            & _mm512_cmpeq_epi64_mask(_mm512_sllv_epi64(mantissa, shift), high);
        mantissa = _mm512_mask_and_epi64(mantissa, tie, mantissa, _mm512_set1_epi64(!1));
        mantissa = _mm512_add_epi64(mantissa, _mm512_and_si512(mantissa, one));
        mantissa = _mm512_srli_epi64::<1>(mantissa);
        let carried = _mm512_cmpge_epu64_mask(mantissa, _mm512_set1_epi64(2 << 52));
        mantissa = _mm512_mask_mov_epi64(mantissa, carried, _mm512_set1_epi64(1 << 52));
        biased_exponent = _mm512_mask_add_epi64(biased_exponent, carried, biased_exponent, one);
        let infinite = _mm512_cmpge_epi64_mask(biased_exponent, _mm512_set1_epi64(0x7FF));
        let bits = _mm512_maskz_or_epi64(
            !zero,
            _mm512_andnot_si512(_mm512_set1_epi64(1 << 52), mantissa),
            _mm512_slli_epi64::<52>(biased_exponent),
        );
        (bits, (in_table & !unsure & !subnormal & !infinite) | zero)
    }

    /// [`super::cell_ends`], 64 bytes at a time: the bytes' offsets where the mask is set are
    /// packed into one register at once, widened and stored sixteen at a time.
    ///
    /// # Safety
    /// The processor must have AVX-512 F, BW and VBMI2.
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi2,popcnt")]
    pub(super) unsafe fn cell_ends(
        text: &[u8],
        separator: u8,
        ends: &mut Vec<u32>,
        line_ends: &mut Vec<u32>,
    ) {
        super::clear_ends(text, ends, line_ends);
        let separators = _mm512_set1_epi8(separator as i8);
        let newlines = _mm512_set1_epi8(b'\n' as i8);
        let offsets: [u8; 64] = std::array::from_fn(|k| k as u8);
        let offsets = _mm512_loadu_si512(offsets.as_ptr() as *const __m512i);
        let runs = separator == b' ';
        // Whether the byte before the block is a space or a line end (the text starts a line).
        let mut after_blank = 1u64;
        let mut at = 0;
        while at + 64 <= text.len() {
            // SAFETY: 64 bytes from `at` are inside `text`.
            let bytes = _mm512_loadu_si512(text.as_ptr().add(at) as *const __m512i);
            let is_newline = _mm512_cmpeq_epi8_mask(bytes, newlines);
            let is_separator = _mm512_cmpeq_epi8_mask(bytes, separators);
            let hits = super::block_ends(is_separator, is_newline, runs, &mut after_blank, 64);
            append(ends, at as u32, hits, offsets);
            append_few(line_ends, at as u32, is_newline);
            at += 64;
        }
        super::tail_ends(text, at, separator, after_blank == 1, ends, line_ends);
    }

    /// [`append`] for a mask with few bits set, as a block's line ends are (rows are longer
    /// than 64 bytes but in narrow tables): the first bit's position is stored whatever the
    /// count, and only a block of two or more takes the loop.
    #[inline(always)]
    fn append_few(list: &mut Vec<u32>, base: u32, mut mask: u64) {
        if list.capacity() - list.len() < 64 {
            list.reserve(list.len() / 2 + 64);
        }
        let count = mask.count_ones() as usize;
        let spare = list.spare_capacity_mut();
        spare[0].write(base + mask.trailing_zeros());
        if count > 1 {
            for slot in &mut spare[1..count] {
                mask &= mask - 1;
                slot.write(base + mask.trailing_zeros());
            }
        }
        // SAFETY: the first `count` spare slots were written above.
        unsafe { list.set_len(list.len() + count) };
    }

    /// Append `base` plus the position of each bit set in `mask`, the first sixteen stored
    /// whatever the count (so that no branch depends on the text but where a block holds
    /// more).
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi2,popcnt")]
    #[inline]
    unsafe fn append(list: &mut Vec<u32>, base: u32, mask: u64, offsets: __m512i) {
        if list.capacity() - list.len() < 64 {
            list.reserve(list.len() / 2 + 64);
        }
        let count = mask.count_ones() as usize;
        let packed = _mm512_maskz_compress_epi8(mask, offsets);
        let base = _mm512_set1_epi32(base as i32);
        let spare = list.spare_capacity_mut().as_mut_ptr() as *mut __m512i;
        // SAFETY: 64 spare slots were made sure of above; sixteen u32 per store.
        _mm512_storeu_si512(
            spare,
            _mm512_add_epi32(_mm512_cvtepu8_epi32(_mm512_castsi512_si128(packed)), base),
        );
        if count > 16 {
            let quarters = [
                _mm512_extracti32x4_epi32::<1>(packed),
                _mm512_extracti32x4_epi32::<2>(packed),
                _mm512_extracti32x4_epi32::<3>(packed),
            ];
            for (k, quarter) in quarters.iter().enumerate().take(count.div_ceil(16) - 1) {
                _mm512_storeu_si512(
                    spare.add(k + 1),
                    _mm512_add_epi32(_mm512_cvtepu8_epi32(*quarter), base),
                );
            }
        }
        // SAFETY: the first `count` spare slots were written just above.
        list.set_len(list.len() + count);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use std::arch::x86_64::*;

    /// Rows are committed to the columns this many at a time.
    const BATCH_ROWS: usize = 256;

    /// The rows of [`FastRows::read`], two cells at a time; `next` and `next_line` are the
    /// indexes in `ends` and `line_ends` of the first at or after `from`.
    ///
    /// # Safety
    /// The processor must have AVX2, BMI1 and BMI2.
    #[target_feature(enable = "avx2,bmi1,bmi2,popcnt")]
    pub(super) unsafe fn read_rows(
        rows: &mut FastRows<'_>,
        from: usize,
        next: (usize, usize),
        first_line: usize,
        out: &mut Window,
    ) -> (usize, usize) {
        read_rows_with::<false>(rows, from, next, first_line, out)
    }

    /// [`read_rows`], eight cells at a time where it can (the pairs take the rest).
    ///
    /// # Safety
    /// The processor must have AVX-512 F, BW, DQ, VL and CD, AVX2, BMI1 and BMI2.
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,avx512cd,avx2,bmi1,bmi2,popcnt")]
    pub(super) unsafe fn read_rows_eight(
        rows: &mut FastRows<'_>,
        from: usize,
        next: (usize, usize),
        first_line: usize,
        out: &mut Window,
    ) -> (usize, usize) {
        read_rows_with::<true>(rows, from, next, first_line, out)
    }

    /// The loop of [`read_rows`] and [`read_rows_eight`], compiled into each for its
    /// processor features.
    #[inline(always)]
    unsafe fn read_rows_with<const EIGHT: bool>(
        rows: &mut FastRows<'_>,
        from: usize,
        (mut next, mut next_line): (usize, usize),
        first_line: usize,
        out: &mut Window,
    ) -> (usize, usize) {
        let FastRows {
            text,
            separator,
            n_columns,
            ref ends,
            ref line_ends,
            ref mut shapes,
            ref mut wide_shapes,
            gaps,
            ..
        } = *rows;
        let n = n_columns;
        // Where an odd row's last value is written a second time.
        let mut spill = vec![0.0f64; BATCH_ROWS];
        let mut targets: Vec<*mut f64> = Vec::with_capacity(n + 1);
        let mut start = from;
        let mut line = first_line;
        loop {
            // A batch of rows, as many as the window has room for.
            let batch = BATCH_ROWS.min(out.room());
            if batch == 0 {
                break;
            }
            let (lines, values) = out.next_slots();
            targets.clear();
            targets.extend(values);
            targets.push(spill.as_mut_ptr());
            let mut done = 0;
            let mut stopped = false;
            while done < batch {
                // The row: its n-th end is the next line end (so the ends before it are
                // separators), or OpenSim's trailing tab is, with the line end next.
                let (Some(&line_end), Some(&nth)) =
                    (line_ends.get(next_line), ends.get(next + n - 1))
                else {
                    stopped = true;
                    break;
                };
                let line_end = line_end as usize;
                let normal = nth as usize == line_end;
                let trailing_tab = !normal
                    && (separator == b'\t' || separator == b' ')
                    && ends.get(next + n).is_some_and(|&e| e as usize == line_end)
                    && text[nth as usize + 1..line_end]
                        .iter()
                        .all(|b| *b == b' ' || *b == b'\r');
                // Every cell is read as 16 or 32 bytes from its start.
                if !(normal || trailing_tab) || line_end + 32 > text.len() {
                    stopped = true;
                    break;
                }
                let carriage_return =
                    usize::from(normal && line_end > start && text[line_end - 1] == b'\r');
                let row_ends = &ends[next..next + n];
                let cell = |k: usize| {
                    let begin = if k == 0 {
                        start
                    } else {
                        row_ends[k - 1] as usize + 1
                    };
                    let mut length = row_ends[k] as usize - begin;
                    if k == n - 1 {
                        length = length.saturating_sub(carriage_return);
                    }
                    (begin, length.min(33) as u32)
                };
                let mut exact = true;
                let mut k = 0;
                // Eight at a time where the processor allows, the row's last eight too (their
                // last end before the carriage return, if any); the pairs take the rest and
                // any eight not read.
                if EIGHT {
                    // Where eight cells from `k` start and their lengths, for the readers of
                    // eight (the row's last eight end before the carriage return, if any).
                    // Where eight cells from `k` start and their lengths, for the readers of
                    // eight (the row's last eight end before the carriage return, if any).
                    // Called here, not in a closure: a closure would not take this function's
                    // target features, and its vector steps would be calls in a portable build.
                    let last_short = |k: usize| {
                        if k + 8 == n {
                            carriage_return as u32
                        } else {
                            0
                        }
                    };
                    while k + 8 <= n {
                        let eight = super::avx512::starts_and_lengths(
                            cell(k).0,
                            &row_ends[k..],
                            last_short(k),
                        );
                        if k + 16 <= n
                            && super::avx512::read_sixteen(
                                shapes,
                                text,
                                [
                                    eight,
                                    super::avx512::starts_and_lengths(
                                        cell(k + 8).0,
                                        &row_ends[k + 8..],
                                        last_short(k + 8),
                                    ),
                                ],
                                &targets[k..k + 16],
                                done,
                                gaps.is_some(),
                            )
                        {
                            #[cfg(test)]
                            tests::EIGHT_READ.with(|count| count.set(count.get() + 2));
                            #[cfg(test)]
                            tests::SIXTEEN_READ.with(|count| count.set(count.get() + 1));
                            k += 16;
                            continue;
                        }
                        if super::avx512::read_eight(
                            shapes,
                            text,
                            eight,
                            &targets[k..k + 8],
                            done,
                            gaps.is_some(),
                        ) {
                            #[cfg(test)]
                            tests::EIGHT_READ.with(|count| count.set(count.get() + 1));
                            k += 8;
                            continue;
                        }
                        // Cells past 16 bytes (17 to 19 digits) eight at a time too.
                        if !super::avx512::read_eight_wide(
                            wide_shapes,
                            text,
                            eight,
                            &targets[k..k + 8],
                            done,
                            gaps.is_some(),
                        ) {
                            break;
                        }
                        k += 8;
                    }
                }
                // Three to seven cells left of a row of eight or more: the row's last eight
                // at once, over cells already read (the same values again), rather than in
                // pairs (measured: faster from three cells on).
                if EIGHT && k + 8 > n && k + 3 <= n && n >= 8 {
                    let last = n - 8;
                    let cells = &row_ends[last..];
                    let short = carriage_return as u32;
                    if super::avx512::read_eight(
                        shapes,
                        text,
                        super::avx512::starts_and_lengths(cell(last).0, cells, short),
                        &targets[last..last + 8],
                        done,
                        gaps.is_some(),
                    ) {
                        #[cfg(test)]
                        tests::TAIL_READ.with(|count| count.set(count.get() + 1));
                        k = n;
                    }
                }
                while k < n {
                    let second = if k + 1 < n { k + 1 } else { k };
                    let (a, b) = (cell(k), cell(second));
                    if second == k && a.1 <= 16 {
                        exact &= read_one(shapes, text, a, targets[k].add(done), gaps.is_some());
                    } else if a.1.max(b.1) <= 16 {
                        exact &= read_pair(
                            shapes,
                            text,
                            (a, b),
                            targets[k].add(done),
                            targets[k + 1].add(done),
                            gaps.is_some(),
                        );
                    } else if EIGHT {
                        exact &= super::avx512::read_two_wide(
                            wide_shapes,
                            text,
                            [a, b],
                            [targets[k].add(done), targets[k + 1].add(done)],
                            gaps.is_some(),
                        );
                    } else {
                        let gaps = gaps.is_some();
                        exact &= read_wide(wide_shapes, text, a, targets[k].add(done), gaps)
                            & read_wide(wide_shapes, text, b, targets[k + 1].add(done), gaps);
                    }
                    k += 2;
                }
                if let Some(time) = gaps {
                    // The time takes no gap: the row-by-row reader says so.
                    exact &= !targets[time].add(done).read().is_nan();
                    // A blank last cell is not a gap to that reader but the end of the line
                    // (after a tab: OpenSim's trailing tab; after spaces: trailing spaces):
                    // the row has a cell fewer. Only a comma makes an empty cell.
                    if separator != b',' {
                        let (begin, length) = cell(n - 1);
                        exact &= !text[begin..begin + length as usize]
                            .iter()
                            .all(|b| *b == b' ');
                    }
                }
                if !exact {
                    stopped = true;
                    break;
                }
                lines.add(done).write(line);
                done += 1;
                line += 1;
                next += n + usize::from(trailing_tab);
                next_line += 1;
                start = line_end + 1;
                if start >= text.len() {
                    stopped = true;
                    break;
                }
            }
            // SAFETY: `done` rows of every column and their lines were written above, within
            // the window's room.
            out.wrote(done);
            if stopped {
                break;
            }
        }
        (start.min(text.len()), line)
    }

    /// The position of every `separator` and `\n` in `text`, in order.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[target_feature(enable = "avx2,bmi1,bmi2,popcnt")]
    pub(super) unsafe fn cell_ends(
        text: &[u8],
        separator: u8,
        ends: &mut Vec<u32>,
        line_ends: &mut Vec<u32>,
    ) {
        super::clear_ends(text, ends, line_ends);
        let separators = _mm256_set1_epi8(separator as i8);
        let newlines = _mm256_set1_epi8(b'\n' as i8);
        let runs = separator == b' ';
        // As in the 64-byte pass.
        let mut after_blank = 1u64;
        let mut at = 0;
        while at + 32 <= text.len() {
            // SAFETY: 32 bytes from `at` are inside `text`.
            let bytes = _mm256_loadu_si256(text.as_ptr().add(at) as *const __m256i);
            let is_newline = _mm256_movemask_epi8(_mm256_cmpeq_epi8(bytes, newlines)) as u32;
            let is_separator = _mm256_movemask_epi8(_mm256_cmpeq_epi8(bytes, separators)) as u32;
            let hits = super::block_ends(
                u64::from(is_separator),
                u64::from(is_newline),
                runs,
                &mut after_blank,
                32,
            ) as u32;
            write_positions(ends, at as u32, hits, 4);
            write_positions(line_ends, at as u32, is_newline, 1);
            at += 32;
        }
        super::tail_ends(text, at, separator, after_blank == 1, ends, line_ends);
    }

    /// Append `base` plus the position of each bit set in `mask`: the first `unrolled`
    /// written whatever the count (the usual count), so that no branch depends on the text
    /// but where a block holds more.
    #[inline(always)]
    fn write_positions(list: &mut Vec<u32>, base: u32, mut mask: u32, unrolled: usize) {
        let count = mask.count_ones() as usize;
        if list.capacity() - list.len() < 32 {
            list.reserve(list.len() / 2 + 32);
        }
        let length = list.len();
        let spare = list.spare_capacity_mut();
        for slot in &mut spare[..unrolled] {
            slot.write(base + mask.trailing_zeros());
            mask &= mask.wrapping_sub(1);
        }
        if count > unrolled {
            for slot in &mut spare[unrolled..count] {
                slot.write(base + mask.trailing_zeros());
                mask &= mask - 1;
            }
        }
        // SAFETY: the first `count` spare slots were written just above.
        unsafe { list.set_len(length + count) };
    }

    /// Two cells (start, length; a length over 16 is not read) with 16 bytes readable from
    /// each start, written to the two slots; whether both were read exactly.
    #[target_feature(enable = "avx2,bmi1,bmi2,popcnt")]
    #[inline]
    unsafe fn read_pair(
        shapes: &mut [Shape],
        text: &[u8],
        ((a, length_a), (b, length_b)): ((usize, u32), (usize, u32)),
        value_a_slot: *mut f64,
        value_b_slot: *mut f64,
        gaps: bool,
    ) -> bool {
        let bytes = _mm256_loadu2_m128i(
            text.as_ptr().add(b) as *const __m128i,
            text.as_ptr().add(a) as *const __m128i,
        );
        let digit_values = _mm256_sub_epi8(bytes, _mm256_set1_epi8(b'0' as i8));
        let is_digit = _mm256_cmpeq_epi8(
            _mm256_min_epu8(digit_values, _mm256_set1_epi8(9)),
            digit_values,
        );
        // Digits become 0, every other byte its value less b'0' (never 0).
        let others = _mm256_andnot_si256(is_digit, digit_values);
        let key_a = key_of(
            _mm256_extract_epi64::<0>(others) as u64,
            _mm256_extract_epi64::<1>(others) as u64,
            length_a,
        );
        let key_b = key_of(
            _mm256_extract_epi64::<2>(others) as u64,
            _mm256_extract_epi64::<3>(others) as u64,
            length_b,
        );
        // A copy: the two cells' shapes may share a slot.
        let shape_a = &shapes[lookup(shapes, key_a)].clone();
        let shape_b = &shapes[lookup(shapes, key_b)];
        let digits = _mm256_and_si256(digit_values, is_digit);
        let significand_shuffle = _mm256_loadu2_m128i(
            shape_b.significand_shuffle.as_ptr() as *const __m128i,
            shape_a.significand_shuffle.as_ptr() as *const __m128i,
        );
        let exponent_shuffle = _mm256_loadu2_m128i(
            shape_b.exponent_shuffle.as_ptr() as *const __m128i,
            shape_a.exponent_shuffle.as_ptr() as *const __m128i,
        );
        // Sixteen digits per 128-bit lane → pairs → quadruples (u32) → two eight-digit
        // halves; the significands' and the exponents' lanes packed together for the last
        // step.
        let tens = _mm256_setr_epi8(
            10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10,
            1, 10, 1, 10, 1, 10, 1,
        );
        let hundreds = _mm256_setr_epi16(
            100, 1, 100, 1, 100, 1, 100, 1, 100, 1, 100, 1, 100, 1, 100, 1,
        );
        let ten_thousands = _mm256_setr_epi16(
            10000, 1, 10000, 1, 10000, 1, 10000, 1, 10000, 1, 10000, 1, 10000, 1, 10000, 1,
        );
        let quadruples =
            |digits: __m256i| _mm256_madd_epi16(_mm256_maddubs_epi16(digits, tens), hundreds);
        let significands = quadruples(_mm256_shuffle_epi8(digits, significand_shuffle));
        let exponents = quadruples(_mm256_shuffle_epi8(digits, exponent_shuffle));
        // Per lane: [significand's high 8, low 8, exponent's high 8, low 8] digits.
        let halves = _mm256_madd_epi16(_mm256_packus_epi32(significands, exponents), ten_thousands);
        let combined = _mm256_add_epi64(
            _mm256_mul_epu32(halves, _mm256_set1_epi64x(100_000_000)),
            _mm256_srli_epi64::<32>(halves),
        );
        let significand_a = _mm256_extract_epi64::<0>(combined) as u64;
        let significand_b = _mm256_extract_epi64::<2>(combined) as u64;
        let exponent_a = (_mm256_extract_epi64::<1>(halves) as u64 >> 32) as i32;
        let exponent_b = (_mm256_extract_epi64::<3>(halves) as u64 >> 32) as i32;
        let (value_a, exact_a) = value_of(&shape_a.form, significand_a, exponent_a, gaps);
        let (value_b, exact_b) = value_of(&shape_b.form, significand_b, exponent_b, gaps);
        // SAFETY: the caller's slots.
        value_a_slot.write(value_a);
        value_b_slot.write(value_b);
        exact_a & exact_b
    }

    /// [`read_pair`] for one cell (a row's odd last one), in half a register.
    #[target_feature(enable = "avx2,bmi1,bmi2,popcnt")]
    #[inline]
    unsafe fn read_one(
        shapes: &mut [Shape],
        text: &[u8],
        (start, length): (usize, u32),
        value_slot: *mut f64,
        gaps: bool,
    ) -> bool {
        let bytes = _mm_loadu_si128(text.as_ptr().add(start) as *const __m128i);
        let digit_values = _mm_sub_epi8(bytes, _mm_set1_epi8(b'0' as i8));
        let is_digit = _mm_cmpeq_epi8(_mm_min_epu8(digit_values, _mm_set1_epi8(9)), digit_values);
        let others = _mm_andnot_si128(is_digit, digit_values);
        let key = key_of(
            _mm_cvtsi128_si64(others) as u64,
            _mm_extract_epi64::<1>(others) as u64,
            length,
        );
        let shape = &shapes[lookup(shapes, key)];
        let digits = _mm_and_si128(digit_values, is_digit);
        // The significand's and the exponent's digits side by side, as in `read_pair`'s
        // lanes.
        let arranged = _mm256_shuffle_epi8(
            _mm256_broadcastsi128_si256(digits),
            _mm256_loadu2_m128i(
                shape.exponent_shuffle.as_ptr() as *const __m128i,
                shape.significand_shuffle.as_ptr() as *const __m128i,
            ),
        );
        let quadruples = _mm256_madd_epi16(
            _mm256_maddubs_epi16(arranged, _mm256_set1_epi16(0x010A)),
            _mm256_set1_epi32(0x0001_0064),
        );
        // [significand's high 8, low 8 | exponent's high 8, low 8] digits.
        let halves = _mm256_madd_epi16(
            _mm256_packus_epi32(
                quadruples,
                _mm256_permute2x128_si256::<0x01>(quadruples, quadruples),
            ),
            _mm256_set1_epi32(0x0001_2710),
        );
        let both = _mm256_extract_epi64::<0>(halves) as u64;
        let significand = (both & 0xFFFF_FFFF) * 100_000_000 + (both >> 32);
        let exponent = (_mm256_extract_epi64::<1>(halves) as u64 >> 32) as i32;
        let (value, exact) = value_of(&shape.form, significand, exponent, gaps);
        // SAFETY: the caller's slot.
        value_slot.write(value);
        exact
    }

    /// One cell (start, length; a length over 32 is not read) with 32 bytes readable from
    /// its start, written to the slot; whether it was read exactly.
    #[target_feature(enable = "avx2,bmi1,bmi2,popcnt")]
    #[inline]
    pub(super) unsafe fn read_wide(
        shapes: &mut [WideShape],
        text: &[u8],
        (start, length): (usize, u32),
        value_slot: *mut f64,
        gaps: bool,
    ) -> bool {
        let bytes = _mm256_loadu_si256(text.as_ptr().add(start) as *const __m256i);
        let digit_values = _mm256_sub_epi8(bytes, _mm256_set1_epi8(b'0' as i8));
        let is_digit = _mm256_cmpeq_epi8(
            _mm256_min_epu8(digit_values, _mm256_set1_epi8(9)),
            digit_values,
        );
        // The key in the register (as four words stored and read back whole it would wait
        // on the stores): bytes past the cell's end zeroed.
        let inside = _mm256_cmpgt_epi8(
            _mm256_set1_epi8(length.min(32) as i8),
            _mm256_setr_epi8(
                0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22,
                23, 24, 25, 26, 27, 28, 29, 30, 31,
            ),
        );
        let key = _mm256_and_si256(_mm256_andnot_si256(is_digit, digit_values), inside);
        let folded = _mm_xor_si128(
            _mm256_castsi256_si128(key),
            _mm256_extracti128_si256::<1>(key),
        );
        let folded = (
            _mm_cvtsi128_si64(folded) as u64,
            _mm_extract_epi64::<1>(folded) as u64,
        );
        let shape = &shapes[wide_lookup(shapes, key, folded, length)];
        let digits = _mm256_and_si256(digit_values, is_digit);
        // Both halves see the first 16 bytes, then the last 16.
        let first = _mm256_permute2x128_si256::<0x00>(digits, digits);
        let second = _mm256_permute2x128_si256::<0x11>(digits, digits);
        let arranged = _mm256_or_si256(
            _mm256_shuffle_epi8(
                first,
                _mm256_loadu_si256(shape.from_first.as_ptr() as *const __m256i),
            ),
            _mm256_shuffle_epi8(
                second,
                _mm256_loadu_si256(shape.from_second.as_ptr() as *const __m256i),
            ),
        );
        let tens = _mm256_set1_epi16(0x010A);
        let hundreds = _mm256_set1_epi32(0x0001_0064);
        let ten_thousands = _mm256_set1_epi32(0x0001_2710);
        // Four-digit groups, then eight: low half [digits -16..-8, -8..], high half [the
        // digits before those, the exponent].
        let quadruples = _mm256_madd_epi16(_mm256_maddubs_epi16(arranged, tens), hundreds);
        let halves = _mm256_madd_epi16(_mm256_packus_epi32(quadruples, quadruples), ten_thousands);
        let low = _mm256_extract_epi64::<0>(halves) as u64;
        let high = _mm256_extract_epi64::<2>(halves) as u64;
        let significand = wide_significand(low, high);
        let (value, exact) = wide_value_of(&shape.form, significand, (high >> 32) as i32, gaps);
        let zeros = _mm256_testz_si256(
            digits,
            _mm256_loadu_si256(shape.zeros.as_ptr() as *const __m256i),
        );
        // SAFETY: the caller's slot.
        value_slot.write(value);
        exact & (zeros == 1)
    }

    /// The slot of the wide shape with this key (32 bytes, and folded to two words),
    /// worked out there if it is not yet.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn wide_lookup(
        shapes: &mut [WideShape],
        key: __m256i,
        (low, high): (u64, u64),
        length: u32,
    ) -> usize {
        let slot = wide_slot_of(low, high, length);
        let held = _mm256_loadu_si256(shapes[slot].key.as_ptr() as *const __m256i);
        let same = _mm256_testz_si256(_mm256_xor_si256(held, key), _mm256_set1_epi8(-1)) == 1;
        if !same || shapes[slot].length != length {
            let mut words = [0u64; 4];
            _mm256_storeu_si256(words.as_mut_ptr() as *mut __m256i, key);
            shapes[slot] = wide_shape_of(words, length);
        }
        slot
    }

    /// A cell's key from its first 16 bytes as two words (digits 0, every other byte its
    /// value less b'0'): the bytes past its `length` cleared.
    #[target_feature(enable = "bmi2")]
    #[inline]
    unsafe fn key_of(low: u64, high: u64, length: u32) -> (u64, u64, u32) {
        (
            _bzhi_u64(low, (8 * length).min(64)),
            _bzhi_u64(high, (8 * length).saturating_sub(64)),
            length,
        )
    }

    /// The slot of the shape with this key, worked out there if it is not yet.
    #[inline(always)]
    fn lookup(shapes: &mut [Shape], (low, high, length): (u64, u64, u32)) -> usize {
        let slot = slot_of(low, high, length);
        let held = &shapes[slot];
        if held.low != low || held.high != high || held.length != length {
            shapes[slot] = shape_of(low, high, length);
        }
        slot
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::text::tests::xorshift;

    /// Random cells: mostly numbers of the shapes the fast path takes (with or without
    /// padding, sign, point, exponent; leading zeros; any length), one in eight anything
    /// near them (doubled signs and points, stray letters, empty parts, a carriage return).
    fn random_cell(next: &mut impl FnMut() -> u64) -> String {
        // Now and then a gap (or what looks like one).
        if next().is_multiple_of(16) {
            let gaps = [
                "NaN", "nan", "", " ", "  NaN ", "-nan", "NAN", "inf", "NaNa", "\r",
            ];
            return gaps[(next() % gaps.len() as u64) as usize].to_string();
        }
        let odd = next().is_multiple_of(8);
        let pick = |next: &mut dyn FnMut() -> u64, plain: &[&str], odd_too: &[&str]| {
            let all: Vec<&str> = plain
                .iter()
                .chain(if odd { odd_too } else { &[] })
                .copied()
                .collect();
            all[(next() % all.len() as u64) as usize].to_string()
        };
        let digits = |next: &mut dyn FnMut() -> u64, count: u64| -> String {
            (0..count)
                .map(|_| char::from(b'0' + (next() % 10) as u8))
                .collect()
        };
        let mut cell = String::new();
        if next().is_multiple_of(4) {
            cell += &" ".repeat((next() % 4) as usize);
        }
        cell += &pick(next, &["", "", "-", "+"], &["--", "-+", "."]);
        let count = next() % 5 + u64::from(!odd);
        cell += &digits(next, count);
        if !next().is_multiple_of(3) {
            cell += &pick(next, &["."], &["..", ""]);
            if next().is_multiple_of(4) {
                cell += &"0".repeat((next() % 4) as usize);
            }
            let count = next() % 9;
            cell += &digits(next, count);
        }
        if next().is_multiple_of(2) {
            cell += &pick(next, &["e", "E"], &["x", "ee", ""]);
            cell += &pick(next, &["", "-", "+"], &["-+", "+-"]);
            // Mostly as writers print them (`e-05`: two digits, small); now and then any
            // digits.
            if odd || next().is_multiple_of(8) {
                let count = next() % 6;
                cell += &digits(next, count);
            } else {
                let width = (next() % 3 + 1) as usize;
                cell += &format!("{:0width$}", next() % 20);
            }
        }
        if next().is_multiple_of(8) {
            cell += &pick(next, &[" ", "  "], &["a", "\r", "\0", "\u{e9}"]);
        }
        cell
    }

    /// What `rows` reads from byte `from` (line number `line`) on, into columns with room for
    /// every line left, and where it stopped.
    fn read_from(
        rows: &mut FastRows<'_>,
        from: usize,
        line: usize,
    ) -> (crate::text::Columns, (usize, usize)) {
        let mut out = crate::text::Columns::new(rows.n_columns);
        let ends_before = rows.line_ends.partition_point(|&end| (end as usize) < from);
        let room = rows.line_ends.len() - ends_before + 1;
        let stop = out
            .fill(vec![(room, rows)], |rows, window| {
                rows.read(from, line, window)
            })
            .pop()
            .expect("one part");
        (out, stop)
    }

    /// Held by the tests that turn the vector reader or its eight at a time off, and by those
    /// that need them on: the switches are the whole process's.
    fn switches() -> std::sync::MutexGuard<'static, ()> {
        static SWITCHES: std::sync::Mutex<()> = std::sync::Mutex::new(());
        SWITCHES
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    thread_local! {
        /// Pairs of wide cells read two to a register, and batches of eight cells read eight
        /// at a time, on this thread (counted by tests that check they are: per thread, so
        /// that other tests reading tables meanwhile do not add to the count).
        pub(super) static TWO_WIDE_READ: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
        pub(super) static EIGHT_READ: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
        /// Of those, the pairs of batches read side by side (`read_sixteen`), and the rows'
        /// last eight read over cells already read.
        pub(super) static SIXTEEN_READ: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
        pub(super) static TAIL_READ: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
        pub(super) static EIGHT_WIDE_READ: std::cell::Cell<usize> =
            const { std::cell::Cell::new(0) };
    }

    /// A cell as writers print numbers (`%.9g`, `%e`, fixed, Python's `repr`, padded), now
    /// and then one of 17 digits (past 16 bytes) or any cell of [`random_cell`]: rows of many
    /// columns whose cells are mostly plain.
    fn writer_cell(next: &mut impl FnMut() -> u64) -> String {
        let magnitude = 10f64.powi((next() % 13) as i32 - 8);
        let value = ((next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * magnitude;
        match next() % 40 {
            0 => random_cell(next),
            1 => format!("{value:.17e}"),
            2 => format!("{value:e}"),
            3 => format!("{value}"),
            4..=17 => format!("{value:.8e}"),
            18..=25 => format!("{value:.9}"),
            26..=29 => format!("{:.3}", value * 1e6),
            30..=33 => format!("{}", (value * 1e9).round()),
            _ => format!("{value:>14.6e}"),
        }
    }

    #[test]
    fn rows_of_many_columns_read_eight_at_a_time_as_str_parse_reads_them() {
        for (k, (separator, n_columns, line_end, gaps)) in [
            (b'\t', 17, "\n", None),
            (b'\t', 9, "\t\n", None),
            (b',', 24, "\r\n", None),
            (b' ', 12, "\n", None),
            (b' ', 17, " \r\n", None),
            (b'\t', 17, "\n", Some(0)),
            (b',', 16, "\n", Some(3)),
            (b'\t', 8, "\r\n", None),
            (b'\t', 16, "\t\r\n", Some(0)),
            (b',', 22, "\r\n", None),
            (b'\t', 11, "\t\n", Some(0)),
            (b' ', 13, "\n", Some(0)),
            (b'\t', 10, "\n", None),
        ]
        .into_iter()
        .enumerate()
        {
            let mut next = xorshift(0xE16E_0000_0000_0001 + k as u64);
            let lines = (separator, n_columns, line_end, false);
            let text = table_text(&mut next, writer_cell, lines, 20_000);
            let (sixteens_before, tails_before) = (SIXTEEN_READ.get(), TAIL_READ.get());
            let Some((read, eights)) =
                check_counted(&text, separator, n_columns, gaps, &EIGHT_READ, 2_000)
            else {
                return;
            };
            let sixteens = SIXTEEN_READ.get() - sixteens_before;
            let tails = TAIL_READ.get() - tails_before;
            eprintln!("{sixteens} read sixteen at a time, {tails} last eights over cells read");
            if avx512_reader_on() {
                assert!(
                    eights > read / 8,
                    "{eights} read eight at a time, {read} rows"
                );
                // Rows of 16 cells or more: their first sixteen side by side.
                assert_eq!(
                    sixteens > read / 8,
                    n_columns >= 16,
                    "{sixteens} read sixteen at a time, {read} rows of {n_columns}"
                );
                // Rows of 8 or more with 3 to 7 cells past their last whole eight.
                assert_eq!(
                    tails > read / 8,
                    n_columns > 8 && n_columns % 8 >= 3,
                    "{tails} last eights read over, {read} rows of {n_columns}"
                );
            }
        }
    }

    /// [`check_reader`] on `text`, which must give more than `least` rows: the rows read and
    /// how far `counter` went meanwhile; None where there is no vector reader to check.
    fn check_counted(
        text: &str,
        separator: u8,
        n_columns: usize,
        gaps: Option<usize>,
        counter: &'static std::thread::LocalKey<std::cell::Cell<usize>>,
        least: usize,
    ) -> Option<(usize, usize)> {
        let before = counter.get();
        let (read, stops) = check_reader(text.as_bytes(), separator, n_columns, gaps);
        if read == usize::MAX {
            return None;
        }
        let counted = counter.get() - before;
        eprintln!(
            "{n_columns} columns by {:?}: {read} rows read, {stops} stops, {counted} counted",
            char::from(separator)
        );
        assert!(read > least, "{read} rows read, {stops} stops");
        Some((read, counted))
    }

    /// Whether the AVX-512 reader (eight cells, two wide cells to a register) runs here.
    fn avx512_reader_on() -> bool {
        std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && EIGHT_ENABLED.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// `rows` lines of cells from `cell`: (separator, cells per line, line end, whether one
    /// line in five has a cell other than the first left empty).
    fn table_text<F: FnMut() -> u64>(
        next: &mut F,
        cell: fn(&mut F) -> String,
        (separator, n_columns, line_end, blanks): (u8, usize, &str, bool),
        rows: usize,
    ) -> String {
        let mut text = String::new();
        for _ in 0..rows {
            let mut cells: Vec<String> = (0..n_columns).map(|_| cell(next)).collect();
            if blanks && next().is_multiple_of(5) {
                cells[1 + next() as usize % (n_columns - 1)].clear();
            }
            text += &cells.join(&char::from(separator).to_string());
            text += line_end;
        }
        text
    }

    /// A cell of 17 to 19 significant digits as the writers of labs' scripts print them:
    /// numpy's `%.18e` (a two-digit signed exponent), the shortest round trip (pandas,
    /// Python's repr), MATLAB's `%.15g`, now and then one too long to read (past 32 bytes), a
    /// narrow one, or one whose 32nd byte is a stray letter, sign or point.
    fn wide_cell(next: &mut impl FnMut() -> u64) -> String {
        let magnitude = 10f64.powi((next() % 17) as i32 - 10);
        let value = ((next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * magnitude;
        let printed = format!("{value:.18e}");
        let (mantissa, exponent) = printed.split_once('e').expect("an exponent");
        let exponent: i32 = exponent.parse().expect("an exponent");
        match next() % 16 {
            0..=6 => format!(
                "{mantissa}e{}{:02}",
                if exponent < 0 { '-' } else { '+' },
                exponent.abs()
            ),
            7..=10 => format!("{value:e}"),
            11 => format!("{value:.15e}"),
            12 => format!("{value}"),
            13 => format!("{:.17}", value * 1e3),
            14 => format!("{value:.9e}"),
            15 if next().is_multiple_of(2) => {
                let stray = ["x", "-", ".", "e"][next() as usize % 4];
                format!("{:>31}{stray}", format!("{value:.16e}"))
            }
            _ => format!("{:>26.16e}", value),
        }
    }

    #[test]
    fn wide_cells_as_writers_print_them_read_as_str_parse_reads_them() {
        for (k, (separator, n_columns, line_end, gaps)) in [
            (b',', 17, "\n", None),
            (b'\t', 6, "\r\n", None),
            (b' ', 9, "\n", None),
            (b',', 16, "\n", Some(0)),
        ]
        .into_iter()
        .enumerate()
        {
            let mut next = xorshift(0x71DE_0000_0000_0001 + k as u64);
            let lines = (separator, n_columns, line_end, gaps.is_some());
            let text = table_text(&mut next, wide_cell, lines, 10_000);
            let eights_before = EIGHT_WIDE_READ.get();
            let Some((read, pairs)) =
                check_counted(&text, separator, n_columns, gaps, &TWO_WIDE_READ, 1_000)
            else {
                return;
            };
            let eights = EIGHT_WIDE_READ.get() - eights_before;
            eprintln!("{eights} batches of eight wide cells");
            if avx512_reader_on() {
                // Eight at a time while eight are left, then two to a register.
                if n_columns >= 8 {
                    assert!(
                        eights > read * (n_columns / 8) / 2,
                        "{eights} batches of eight wide cells, {read} rows"
                    );
                }
                if !n_columns.is_multiple_of(8) {
                    assert!(
                        pairs > read,
                        "{pairs} pairs read two to a register, {read} rows"
                    );
                }
            }
        }
    }

    /// A wide shape's slot holding another shape is told apart when cells are read eight at
    /// a time: one whose key differs only in its last eight bytes (the exponent's sign), and
    /// one of the same key but another length (a digit fewer). Such a shape is put in the
    /// slot of the rows' cells before they are read (two shapes of a file seldom share a
    /// slot, and the hash spreads shapes this alike apart).
    #[test]
    fn a_wide_shape_in_another_shapes_slot_is_not_taken_for_it() {
        fn key_of_cell(cell: &str) -> [u64; 4] {
            let mut bytes = [0u8; 32];
            for (to, from) in bytes.iter_mut().zip(cell.bytes()) {
                let value = from.wrapping_sub(b'0');
                *to = if value <= 9 { 0 } else { value };
            }
            std::array::from_fn(|k| u64::from_le_bytes(bytes[8 * k..8 * k + 8].try_into().unwrap()))
        }
        let mut next = xorshift(0x5A3E_5107_0000_0001);
        let mut digits = |n: usize| -> String {
            (0..n)
                .map(|_| char::from(b'0' + (next() % 10) as u8))
                .collect()
        };
        for (cell, impostor) in [
            (
                "     -1.234567890123456789e-05",
                "     -1.234567890123456789e+05",
            ),
            ("0.00000000001234567890123", "0.0000000000123456789012"),
        ] {
            let (key, impostor_key) = (key_of_cell(cell), key_of_cell(impostor));
            let rows_text: String = (0..100)
                .map(|_| {
                    let row: Vec<String> = (0..8)
                        .map(|_| {
                            cell.chars()
                                .enumerate()
                                .map(|(at, c)| {
                                    // The digits after the leading zeros, random.
                                    if c.is_ascii_digit() && (at > 14 || !cell.starts_with('0')) {
                                        digits(1).chars().next().unwrap()
                                    } else {
                                        c
                                    }
                                })
                                .collect()
                        })
                        .collect();
                    row.join(",") + "\n"
                })
                .collect();
            let expected = expected_rows(rows_text.as_bytes(), b',', 8, None);
            let _switches = switches();
            let Some(mut rows) = FastRows::new(rows_text.as_bytes(), b',', 8, None) else {
                return;
            };
            let slot = wide_slot_of(key[0] ^ key[2], key[1] ^ key[3], cell.len() as u32);
            rows.shapes = vec![NO_SHAPE; SHAPE_SLOTS];
            rows.wide_shapes = vec![NO_WIDE_SHAPE; WIDE_SHAPE_SLOTS];
            rows.wide_shapes[slot] = wide_shape_of(impostor_key, impostor.len() as u32);
            let (out, _) = read_from(&mut rows, 0, 0);
            // All but the last row: its cells have no 32 bytes after their starts.
            assert_eq!(out.lines.len(), 99, "{cell:?}");
            for (k, want) in expected[..99].iter().enumerate() {
                let want = want.as_ref().expect("a row of numbers");
                for (c, value) in want.iter().enumerate() {
                    assert_eq!(
                        out.values[c][k].to_bits(),
                        value.to_bits(),
                        "{cell:?} row {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn rows_read_as_str_parse_reads_every_cell() {
        // Tabs and an odd count; commas, an even count and Windows line ends; one column
        // and OpenSim's trailing tab.
        rows_read_as_str_parse_reads(b'\t', 5, "\n", 1, None);
        rows_read_as_str_parse_reads(b',', 4, "\r\n", 2, None);
        rows_read_as_str_parse_reads(b'\t', 1, "\t\n", 3, None);
        // Runs of spaces (cells padded with spaces on either side), a trailing space.
        rows_read_as_str_parse_reads(b' ', 4, "\n", 4, None);
        rows_read_as_str_parse_reads(b' ', 3, " \r\n", 5, None);
        // Gaps allowed (empty and NaN cells read as NaN but in the time column).
        rows_read_as_str_parse_reads(b'\t', 5, "\n", 6, Some(0));
        rows_read_as_str_parse_reads(b',', 4, "\r\n", 7, Some(2));
        rows_read_as_str_parse_reads(b'\t', 3, "\t\n", 8, Some(0));
        rows_read_as_str_parse_reads(b' ', 4, "\n", 9, Some(1));
    }

    /// Every table of the project's real data and fixtures (OpenSim's padded cells, CSV,
    /// .mot, 17-digit numbers) read with the vector reader and without it: the same tables bit
    /// for bit, and the same errors.
    #[test]
    fn real_files_read_the_same_with_and_without_the_vector_reader() {
        use std::sync::atomic::Ordering;
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut files = table_files(&root);
        assert!(files.len() > 40, "{} files", files.len());
        // Every .sto/.mot also as written with runs of spaces (and one space) for tabs.
        let spaced = std::env::temp_dir().join(format!("myodyn-cells-{}", std::process::id()));
        std::fs::create_dir_all(&spaced).unwrap();
        for (k, file) in files.clone().iter().enumerate() {
            if file.extension().is_some_and(|e| e == "csv") {
                continue;
            }
            let text = std::fs::read_to_string(file).unwrap();
            for (run, spaces) in ["   ", " "].iter().enumerate() {
                let copy = spaced.join(format!("{k}_{run}.sto"));
                std::fs::write(&copy, text.replace('\t', spaces)).unwrap();
                files.push(copy);
            }
        }
        let options = crate::ReadOptions::default();
        let read = |path: &std::path::Path| match crate::read_table(path, &options) {
            Ok(table) => Ok((
                table.labels().to_vec(),
                table.time().iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                table
                    .columns()
                    .iter()
                    .map(|c| c.iter().map(|v| v.to_bits()).collect())
                    .collect::<Vec<Vec<u64>>>(),
            )),
            Err(e) => Err(e.to_string()),
        };
        let _switches = switches();
        let vector: Vec<_> = files.iter().map(|f| read(f)).collect();
        EIGHT_ENABLED.store(false, Ordering::Relaxed);
        let pairs: Vec<_> = files.iter().map(|f| read(f)).collect();
        EIGHT_ENABLED.store(true, Ordering::Relaxed);
        ENABLED.store(false, Ordering::Relaxed);
        let scalar: Vec<_> = files.iter().map(|f| read(f)).collect();
        ENABLED.store(true, Ordering::Relaxed);
        for (((file, vector), pairs), scalar) in files.iter().zip(&vector).zip(&pairs).zip(&scalar)
        {
            assert!(vector == scalar, "{} reads differently", file.display());
            assert!(
                pairs == scalar,
                "{} reads differently two at a time",
                file.display()
            );
        }
        std::fs::remove_dir_all(&spaced).unwrap();
    }

    /// Tables with gaps — a channel of NaN throughout, and empty, blank and NaN cells here
    /// and there — as .sto by tabs (with and without OpenSim's trailing tab), by runs of
    /// spaces, and as CSV, read with gaps allowed and refused, with the vector reader and
    /// without it: the same tables bit for bit, the same errors.
    #[test]
    fn gaps_read_the_same_with_and_without_the_vector_reader() {
        use std::sync::atomic::Ordering;
        let folder = std::env::temp_dir().join(format!("myodyn-gaps-{}", std::process::id()));
        std::fs::create_dir_all(&folder).unwrap();
        let mut next = xorshift(0x6A95_0000_1234_5678);
        let rows = 3000;
        // Five columns (two cells at a time) and seventeen (eight at a time).
        for (k, (extension, separator, line_end, width)) in [
            ("sto", "\t", "\n", 5),
            ("sto", "\t", "\t\n", 5),
            ("sto", " ", "\n", 5),
            ("sto", "   ", " \r\n", 5),
            ("csv", ",", "\r\n", 5),
            ("sto", "\t", "\n", 17),
            ("sto", "\t", "\t\n", 17),
            ("sto", " ", "\n", 17),
            ("csv", ",", "\r\n", 17),
        ]
        .into_iter()
        .enumerate()
        {
            let labels = std::iter::once("time".to_string())
                .chain((1..width).map(|c| format!("channel{c}")))
                .collect::<Vec<_>>()
                .join(separator);
            let mut text = if extension == "sto" {
                format!("gaps\nversion=1\nnRows={rows}\nnColumns={width}\nendheader\n{labels}\n")
            } else {
                format!("{labels}\n")
            };
            let gaps: &[&str] = if separator.starts_with(' ') {
                &["NaN", "nan", "-nan", "NAN"]
            } else {
                &["NaN", "nan", "", " ", "  NaN "]
            };
            for row in 0..rows {
                // The CSV's time has a gap in one row: an error either way.
                let mut cells = vec![if extension == "csv" && row == 1500 {
                    "NaN".to_string()
                } else {
                    format!("{}", row as f64 / 2000.0)
                }];
                for column in 1..width {
                    cells.push(if column == 2 {
                        "NaN".to_string()
                    } else if next().is_multiple_of(10) {
                        // A blank last cell after a tab ends the line (a cell fewer).
                        let gaps = if column == width - 1 {
                            &gaps[..2]
                        } else {
                            gaps
                        };
                        gaps[(next() % gaps.len() as u64) as usize].to_string()
                    } else {
                        let value = (next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                        match next() % 3 {
                            0 => format!("{value:.9}"),
                            1 => format!("{value:e}"),
                            _ => format!("{:.17e}", value * 1e-3),
                        }
                    });
                }
                text += &cells.join(separator);
                text += line_end;
            }
            let path = folder.join(format!("gaps_{k}.{extension}"));
            std::fs::write(&path, &text).unwrap();
            for allow_gaps in [true, false] {
                let options = crate::ReadOptions {
                    allow_gaps,
                    ..Default::default()
                };
                let read = || match crate::read_table(&path, &options) {
                    Ok(table) => Ok(table
                        .columns()
                        .iter()
                        .map(|c| c.iter().map(|v| v.to_bits()).collect())
                        .collect::<Vec<Vec<u64>>>()),
                    Err(e) => Err(e.to_string()),
                };
                let _switches = switches();
                let vector = read();
                ENABLED.store(false, Ordering::Relaxed);
                let scalar = read();
                ENABLED.store(true, Ordering::Relaxed);
                assert!(
                    vector == scalar,
                    "{} (allow_gaps {allow_gaps})",
                    path.display()
                );
                assert_eq!(
                    vector.is_ok(),
                    allow_gaps && extension != "csv",
                    "{}: {vector:?}",
                    path.display()
                );
            }
        }
        std::fs::remove_dir_all(&folder).unwrap();
    }

    /// A recording whose first 200 rows hold a NaN (a channel not yet connected) and the rest
    /// plain numbers: the row-by-row reader takes the NaN rows, and the vector reader takes
    /// the rows after them again.
    #[test]
    fn the_vector_reader_takes_over_again_after_rows_it_cannot_read() {
        let mut text = String::new();
        for k in 0..1000 {
            let second = if k < 200 {
                "NaN".to_string()
            } else {
                format!("{}.25", k)
            };
            text += &format!("{}.5\t{second}\n", k);
        }
        let _switches = switches();
        let Some(mut rows) = FastRows::new(text.as_bytes(), b'\t', 2, None) else {
            return;
        };
        let (mut start, mut line, mut read) = (0, 0, 0);
        while start < text.len() {
            let (out, (stop, stop_line)) = read_from(&mut rows, start, line);
            read += out.lines.len();
            // The row it stopped at, as the row-by-row reader would.
            match memchr::memchr(b'\n', &text.as_bytes()[stop..]) {
                Some(end) => (start, line) = (stop + end + 1, stop_line + 1),
                None => break,
            }
        }
        // All but the NaN rows, the last (within 32 bytes of the end) and those skipped
        // while the reader waited (at most 64 between tries).
        assert!(read > 1000 - 200 - 64 - 1, "{read} rows read");
    }

    #[test]
    fn blank_and_short_lines_stop_the_reader_where_they_are() {
        let tail = "1.5\r\n".repeat(16);
        for (text, n_columns, from, rows_read) in [
            (format!("\n{tail}"), 1, 0, 0),
            (format!("\n{tail}"), 1, 1, 9),
            (format!("\r\n{tail}"), 1, 0, 0),
            (format!("2\t3\n4\n{tail}"), 2, 0, 1),
            (format!("2\t3\t\n{tail}"), 2, 0, 1),
            ("7\n".to_string(), 1, 0, 0),
        ] {
            let _switches = switches();
            let Some(mut rows) = FastRows::new(text.as_bytes(), b'\t', n_columns, None) else {
                return;
            };
            let (out, (stop, line)) = read_from(&mut rows, from, 10);
            assert_eq!(out.lines.len(), rows_read, "{text:?}");
            assert_eq!(line, 10 + rows_read, "{text:?}");
            assert!(stop >= from && stop <= text.len(), "{text:?}");
            // The rows read end 32 bytes or more before the text does.
            if n_columns == 1 && rows_read > 0 {
                assert!(out.values[0].iter().all(|v| *v == 1.5));
            }
        }
    }

    /// The separator and line-end passes (32 and 64 bytes at a time) against a plain scan,
    /// on texts of every length up to 300 and a long one, dense and sparse in separators.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn both_passes_find_every_separator_and_line_end() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let with_64 = std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512vbmi2");
        let mut next = xorshift(0x0E4D_5EA2_C4E5_0064);
        let mut lengths: Vec<usize> = (0..300).collect();
        lengths.extend([4096, 100_003]);
        for length in lengths {
            for (density, separator) in
                [(2u64, b'\t'), (7, b'\t'), (60, b'\t'), (3, b' '), (9, b' ')]
            {
                let text: Vec<u8> = (0..length)
                    .map(|_| match next() % density {
                        0 => separator,
                        1 => b'\n',
                        _ => b"0123456789.-e,\r \t"[(next() % 17) as usize],
                    })
                    .collect();
                // A space ends a cell where it follows neither a space nor a line start.
                let is_end = |k: usize| match text[k] {
                    b'\n' => true,
                    b' ' if separator == b' ' => k > 0 && !matches!(text[k - 1], b' ' | b'\n'),
                    byte => byte == separator,
                };
                let want_ends: Vec<u32> = (0..length)
                    .filter(|&k| is_end(k))
                    .map(|k| k as u32)
                    .collect();
                let want_lines: Vec<u32> = (0..length as u32)
                    .filter(|&k| text[k as usize] == b'\n')
                    .collect();
                let (mut ends, mut line_ends) = (vec![7], vec![7]);
                // SAFETY: AVX2 checked above (BMI with it on every such processor).
                unsafe { avx2::cell_ends(&text, separator, &mut ends, &mut line_ends) };
                assert_eq!((&ends, &line_ends), (&want_ends, &want_lines), "{length}");
                if with_64 {
                    let (mut ends, mut line_ends) = (vec![7], vec![7]);
                    // SAFETY: checked above.
                    unsafe { avx512::cell_ends(&text, separator, &mut ends, &mut line_ends) };
                    assert_eq!((&ends, &line_ends), (&want_ends, &want_lines), "{length}");
                }
            }
        }
    }

    /// Eisel–Lemire against `str::parse` of the same digits and power: random significands
    /// of 1 to 19 digits at every power of ten it takes, and exact ties between two doubles
    /// (which round to even).
    #[test]
    fn eisel_lemire_rounds_as_str_parse() {
        let mut next = xorshift(0xE15E_1E31_2021_0001);
        let mut undecided = 0;
        let mut decided = 0;
        let check = |significand: u64, power: i32, undecided: &mut usize, decided: &mut usize| {
            let want: f64 = format!("{significand}e{power}").parse().unwrap();
            match eisel_lemire(significand, power) {
                Some(value) => {
                    assert_eq!(value.to_bits(), want.to_bits(), "{significand}e{power}");
                    *decided += 1;
                }
                // Left to `str::parse`: only near ties, subnormals and infinities.
                None => *undecided += 1,
            }
        };
        for _ in 0..1_000_000 {
            let digits = next() % 19 + 1;
            let significand = next() % 10u64.pow(digits as u32);
            let power = (next() % 651) as i32 - 342;
            check(significand, power, &mut undecided, &mut decided);
        }
        // Past the doubles' range (subnormal, infinite) some 5 %; then the powers numbers are
        // printed with, where nearly all are decided.
        assert!(undecided < 70_000, "{undecided} undecided of {decided}");
        undecided = 0;
        for _ in 0..1_000_000 {
            let significand = next() % 10_000_000_000_000_000_000;
            let power = (next() % 60) as i32 - 40;
            check(significand, power, &mut undecided, &mut decided);
        }
        assert!(undecided < 100, "{undecided} undecided of {decided}");
        // Ties: an odd multiple u of 5^power with 54 bits is halfway between two doubles.
        let mut ties = 0;
        for power in 0..=23i32 {
            let five = 5u64.pow(power as u32);
            for _ in 0..2000 {
                let low = (1u64 << 53).div_ceil(five);
                let high = ((1u64 << 54) - 1) / five;
                if high < low {
                    continue;
                }
                let u = (low + next() % (high - low + 1)) | 1;
                if u > high || (u * five).trailing_zeros() != 0 {
                    continue;
                }
                check(u, power, &mut undecided, &mut decided);
                ties += 1;
            }
        }
        assert!(ties > 10_000, "{ties} ties");
        for (significand, power) in [
            (9_007_199_254_740_993, 0),
            (9_007_199_254_740_995, 0),
            (1, 308),
            (17_976_931_348_623_157, 292),
            (22_250_738_585_072_014, -324),
            (1, -342),
            (9_999_999_999_999_999_999, -342),
            (1, 0),
            (0, 400),
        ] {
            check(significand, power, &mut undecided, &mut decided);
        }
    }

    /// Tables as numpy's `savetxt` (`%.18e`), pandas and Python (shortest, `e-05`), MATLAB
    /// (`%.15g`) and `%.17g` print them: every row is read by the vector reader (cells of 17
    /// to 32 bytes, significands past 2^53) and equals `str::parse`.
    /// Eisel–Lemire eight lanes at a time against one at a time (itself checked against
    /// `str::parse` above), lane for lane: the bits where the scalar function decides, and
    /// undecided where it does not. Random significands of 1 to 19 digits at powers within
    /// and past the table, the powers numbers are printed with, zeros, ties between two
    /// doubles (at every power where one can be) and their neighbours, and the doubles'
    /// ends.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn eisel_lemire_eight_at_a_time_as_one_at_a_time() {
        if !(std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512cd"))
        {
            return;
        }
        #[target_feature(enable = "avx512f,avx512dq,avx512cd")]
        unsafe fn eight(significands: [u64; 8], powers: [i64; 8]) -> ([u64; 8], u8) {
            use std::arch::x86_64::*;
            let (bits, read) = avx512::eisel_lemire_eight(
                _mm512_loadu_si512(significands.as_ptr() as *const __m512i),
                _mm512_loadu_si512(powers.as_ptr() as *const __m512i),
            );
            let mut out = [0u64; 8];
            _mm512_storeu_si512(out.as_mut_ptr() as *mut __m512i, bits);
            (out, read)
        }
        let mut next = xorshift(0xE15E_1E31_0008_0001);
        let mut cases: Vec<(u64, i32)> = Vec::new();
        for _ in 0..400_000 {
            let digits = next() % 19 + 1;
            let significand = next() % 10u64.pow(digits as u32);
            cases.push((significand, (next() % 700) as i32 - 360));
            let significand = next() % 10_000_000_000_000_000_000;
            cases.push((significand, (next() % 60) as i32 - 40));
        }
        // Eight lanes at a time within the window of powers picked from registers, at its ends
        // too, and with one lane just past either end (the table's words then).
        let window = avx512::WINDOW_FIRST_POWER;
        for k in 0..200_000 {
            let significand = next() % 10_000_000_000_000_000_000;
            let power = match k % 64 {
                0 => window,
                1 => window + 31,
                7 if k % 128 == 7 => window - 1,
                7 => window + 32,
                _ => window + (next() % 32) as i32,
            };
            cases.push((significand, power));
        }
        // Ties: u × 5^power with 54 bits, u odd, is halfway between two doubles; shifted left
        // it stays so; one either side is not.
        for power in 0..=23i32 {
            let five = 5u64.pow(power as u32);
            let (low, high) = ((1u64 << 53).div_ceil(five), ((1u64 << 54) - 1) / five);
            for _ in 0..2000 {
                if high < low {
                    break;
                }
                let u = (low + next() % (high - low + 1)) | 1;
                if u > high {
                    continue;
                }
                let shifted = u << (next() % u64::from(u.leading_zeros() + 1));
                for significand in [u, shifted, u - 1, u + 1] {
                    cases.push((significand, power));
                }
            }
        }
        // Halfway at negative powers: (2m + 1) × 5^k is (2m + 1) / 2^k at 10^-k.
        for power in -4..=-1i32 {
            for _ in 0..2000 {
                let odd = ((1u64 << 53) + next() % (1u64 << 53)) | 1;
                if let Some(significand) = odd.checked_mul(5u64.pow(power.unsigned_abs())) {
                    cases.extend([(significand, power), (significand + 1, power)]);
                }
            }
        }
        cases.extend([
            (9_007_199_254_740_993, 0),
            (9_007_199_254_740_995, 0),
            (1, 308),
            (17_976_931_348_623_157, 292),
            (17_976_931_348_623_159, 292),
            (22_250_738_585_072_014, -324),
            (1, -342),
            (1, -343),
            (9_999_999_999_999_999_999, -342),
            (9_999_999_999_999_999_999, 308),
            (1, 0),
            (0, 400),
            (0, -400),
            (0, 0),
            (u64::MAX, 0),
        ]);
        let (mut read, mut unread) = (0, 0);
        for chunk in cases.chunks(8) {
            let mut significands = [0u64; 8];
            let mut powers = [0i64; 8];
            for (k, &(significand, power)) in chunk.iter().enumerate() {
                (significands[k], powers[k]) = (significand, i64::from(power));
            }
            // SAFETY: the processor has the features (checked above).
            let (bits, lanes_read) = unsafe { eight(significands, powers) };
            for k in 0..8 {
                let (significand, power) = (significands[k], powers[k] as i32);
                match eisel_lemire(significand, power) {
                    Some(value) => {
                        assert!(lanes_read >> k & 1 == 1, "{significand}e{power} not read");
                        assert_eq!(bits[k], value.to_bits(), "{significand}e{power}");
                        read += 1;
                    }
                    None => {
                        assert!(lanes_read >> k & 1 == 0, "{significand}e{power} read");
                        unread += 1;
                    }
                }
            }
        }
        // Every branch taken: both outcomes many times.
        assert!(
            read > 700_000 && unread > 20_000,
            "{read} read, {unread} not"
        );
    }

    /// The slots of wide shapes hashed eight at a time are those of `wide_slot_of` (were
    /// they not, every batch would find its shapes missing and take the slower way).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn wide_slots_eight_at_a_time_as_one_at_a_time() {
        if !(std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq"))
        {
            return;
        }
        #[target_feature(enable = "avx512f,avx512dq")]
        unsafe fn eight(lows: [u64; 8], highs: [u64; 8], lengths: [u64; 8]) -> [u64; 8] {
            use std::arch::x86_64::*;
            let load = |words: &[u64; 8]| _mm512_loadu_si512(words.as_ptr() as *const __m512i);
            let slots = avx512::wide_slots_eight(load(&lows), load(&highs), load(&lengths));
            let mut out = [0u64; 8];
            _mm512_storeu_si512(out.as_mut_ptr() as *mut __m512i, slots);
            out
        }
        let mut next = xorshift(0x5107_0008_0000_0001);
        for _ in 0..10_000 {
            let lows = [(); 8].map(|_| next());
            let highs = [(); 8].map(|_| next());
            let lengths = [(); 8].map(|_| next() % 33);
            // SAFETY: the processor has the features (checked above).
            let slots = unsafe { eight(lows, highs, lengths) };
            for k in 0..8 {
                let want = wide_slot_of(lows[k], highs[k], lengths[k] as u32);
                assert_eq!(slots[k] as usize, want, "lane {k}");
            }
        }
    }

    #[test]
    fn long_numbers_are_read_as_str_parse_reads_them() {
        let mut next = xorshift(0x1234_5678_9ABC_DEF0);
        let random_value = |next: &mut dyn FnMut() -> u64| {
            let magnitude = 10f64.powi((next() % 16) as i32 - 8);
            let fraction = (next() >> 11) as f64 / (1u64 << 53) as f64;
            let sign = if next().is_multiple_of(2) { 1.0 } else { -1.0 };
            sign * fraction * magnitude
        };
        // Python's exponent: a sign and at least two digits.
        let python_exponent = |text: String| -> String {
            let (mantissa, exponent) = text.split_once('e').unwrap();
            let exponent: i32 = exponent.parse().unwrap();
            let sign = if exponent < 0 { '-' } else { '+' };
            format!("{mantissa}e{sign}{:02}", exponent.abs())
        };
        let styles: [&dyn Fn(f64) -> String; 5] = [
            &|v| python_exponent(format!("{v:.18e}")),
            &|v| python_exponent(format!("{v:e}")),
            &|v| {
                if (1e-4..1e16).contains(&v.abs()) {
                    format!("{v}")
                } else {
                    python_exponent(format!("{v:e}"))
                }
            },
            &|v| python_exponent(format!("{v:.14e}")),
            &|v| format!("{v:.16e}"),
        ];
        for (k, style) in styles.iter().enumerate() {
            for separator in [b',', b'\t'] {
                let mut text = String::new();
                let rows = 20_000;
                for _ in 0..rows {
                    let cells: Vec<String> =
                        (0..5).map(|_| style(random_value(&mut next))).collect();
                    text += &cells.join(&char::from(separator).to_string());
                    text += "\n";
                }
                let (read, stops) = check_reader(text.as_bytes(), separator, 5, None);
                if read == usize::MAX {
                    return;
                }
                // All rows but those within 32 bytes of the end, and a rare undecided one.
                assert!(
                    read >= rows - 20,
                    "style {k}: {read} of {rows} read, {stops} stops"
                );
            }
        }
    }

    fn rows_read_as_str_parse_reads(
        separator: u8,
        n_columns: usize,
        line_end: &str,
        seed: u64,
        gaps: Option<usize>,
    ) {
        let mut next = xorshift(0x5EED_1234_9876_ABCD ^ seed);
        let mut text = String::new();
        for _ in 0..100_000 {
            let cells: Vec<String> = (0..n_columns).map(|_| random_cell(&mut next)).collect();
            text += &cells.join(&char::from(separator).to_string());
            text += line_end;
        }
        let (read, stops) = check_reader(text.as_bytes(), separator, n_columns, gaps);
        // Most rows have some cell the fast path refuses; enough are read to count.
        eprintln!("{read} rows read, {stops} stops");
        assert!(read > 20_000, "{read} rows read, {stops} stops");
    }

    /// What each line of `text` must read as, if the reader reads it: its cells by
    /// `str::parse` (spaces trimmed; one `\r` ends a line; a tab and nothing but white space
    /// after it end a tab-separated line), or None where a cell is not a finite number or the
    /// count is not `n_columns` (the reader must then stop there). With `gaps` (the time
    /// column's index) a cell of spaces or NaN is NaN, but in the time column.
    fn expected_rows(
        text: &[u8],
        separator: u8,
        n_columns: usize,
        gaps: Option<usize>,
    ) -> Vec<Option<Vec<f64>>> {
        let value = |k: usize, cell: &str| -> Option<f64> {
            let parsed = cell.parse::<f64>();
            if let Some(time) = gaps {
                if cell.is_empty() || parsed.as_ref().is_ok_and(|v| v.is_nan()) {
                    return (k != time).then_some(f64::NAN);
                }
            }
            parsed.ok().filter(|v| v.is_finite())
        };
        let mut lines: Vec<&[u8]> = text.split(|b| *b == b'\n').collect();
        lines.pop(); // after the last line end
        lines
            .into_iter()
            .map(|line| {
                let line = line.strip_suffix(b"\r").unwrap_or(line);
                if separator == b' ' {
                    // As the row-by-row reader splits a line without tabs.
                    if line.contains(&b'\t') {
                        return None;
                    }
                    let cells: Vec<&[u8]> = line
                        .split(|b| b.is_ascii_whitespace())
                        .filter(|c| !c.is_empty())
                        .collect();
                    if cells.len() != n_columns {
                        return None;
                    }
                    return cells
                        .iter()
                        .enumerate()
                        .map(|(k, cell)| value(k, std::str::from_utf8(cell).ok()?))
                        .collect();
                }
                let mut cells: Vec<&[u8]> = line.split(|b| *b == separator).collect();
                // The row-by-row reader drops a last cell of white space after a tab.
                if separator == b'\t'
                    && cells.len() > 1
                    && cells
                        .last()
                        .is_some_and(|c| c.iter().all(u8::is_ascii_whitespace))
                {
                    cells.pop();
                }
                if cells.len() != n_columns {
                    return None;
                }
                cells
                    .iter()
                    .enumerate()
                    .map(|(k, cell)| value(k, std::str::from_utf8(cell).ok()?.trim_matches(' ')))
                    .collect()
            })
            .collect()
    }

    /// Read `text` with the vector reader as the row-by-row reader uses it (each row where it
    /// stops is skipped, and reading goes on after it), checking every row read against
    /// [`expected_rows`]: the rows read and the stops.
    fn check_reader(
        bytes: &[u8],
        separator: u8,
        n_columns: usize,
        gaps: Option<usize>,
    ) -> (usize, usize) {
        let expected = expected_rows(bytes, separator, n_columns, gaps);
        let text = String::from_utf8_lossy(bytes);
        let _switches = switches();
        let Some(mut rows) = FastRows::new(bytes, separator, n_columns, gaps) else {
            eprintln!("no AVX2 here: nothing to check");
            return (usize::MAX, 0);
        };
        let mut start = 0;
        let mut line = 0;
        let mut read = 0;
        let mut stops = 0;
        while start < bytes.len() {
            rows.fruitless = 0;
            let (out, (stop, stop_line)) = read_from(&mut rows, start, line);
            for (k, &row_line) in out.lines.iter().enumerate() {
                assert_eq!(row_line, line + k);
                let want = expected[row_line].as_ref().unwrap_or_else(|| {
                    panic!(
                        "line {row_line} read although a cell is not a number: {:?}",
                        text.lines().nth(row_line)
                    )
                });
                for (c, value) in want.iter().enumerate() {
                    assert_eq!(
                        out.values[c][k].to_bits(),
                        value.to_bits(),
                        "line {row_line} column {c}: {:?}",
                        text.lines().nth(row_line)
                    );
                }
                read += 1;
            }
            assert_eq!(stop_line, line + out.lines.len());
            let Some(line_end) = memchr::memchr(b'\n', &bytes[stop..]) else {
                break;
            };
            start = stop + line_end + 1;
            line = stop_line + 1;
            stops += 1;
        }
        (read, stops)
    }

    /// The data rows of every .sto, .mot and .csv of the project (real OpenSim outputs, the
    /// fixtures), mutated where numbers go wrong — a byte replaced by a digit, a sign, a point,
    /// an exponent letter, a space, a separator, a line end, a letter or a NUL; a byte deleted
    /// or inserted — and read: every row read equals `str::parse` of its cells.
    #[test]
    fn mutants_of_real_rows_read_as_str_parse_reads_them() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut next = xorshift(0xD1FF_E4E7_1A11_5EED);
        let mut checked = 0;
        let mut read = 0;
        for file in table_files(&root) {
            let bytes = std::fs::read(&file).unwrap();
            let (separator, labels_line) = if file.extension().is_some_and(|e| e == "csv") {
                (b',', 0)
            } else {
                let Some(end) = bytes.windows(10).position(|w| w == b"endheader\n") else {
                    continue;
                };
                (
                    b'\t',
                    bytes[..end].iter().filter(|b| **b == b'\n').count() + 1,
                )
            };
            let lines: Vec<&[u8]> = bytes.split(|b| *b == b'\n').collect();
            let Some(labels) = lines.get(labels_line) else {
                continue;
            };
            let n_columns = labels
                .split(|b| *b == separator)
                .filter(|l| !l.trim_ascii().is_empty())
                .count();
            let body: Vec<u8> =
                lines[labels_line + 1..lines.len().min(labels_line + 301)].join(&b'\n');
            if body.len() < 64 || n_columns == 0 {
                continue;
            }
            let alphabet = b"0123456789.-+eE \t\r\n,x\0";
            // A .sto/.mot also as written with runs of spaces for tabs.
            let spaced: Vec<u8> = String::from_utf8_lossy(&body)
                .replace('\t', "   ")
                .into_bytes();
            let variants = if separator == b'\t' {
                vec![(body.clone(), b'\t'), (spaced, b' ')]
            } else {
                vec![(body.clone(), separator)]
            };
            for (body, separator) in variants.into_iter().cycle().take(40) {
                let mut mutant = body.clone();
                for _ in 0..1 + next() % 4 {
                    let at = (next() % mutant.len() as u64) as usize;
                    let byte = alphabet[(next() % alphabet.len() as u64) as usize];
                    match next() % 4 {
                        0 => {
                            mutant.remove(at);
                        }
                        1 => mutant.insert(at, byte),
                        _ => mutant[at] = byte,
                    }
                }
                mutant.push(b'\n');
                let (rows, _) = check_reader(&mutant, separator, n_columns, None);
                if rows == usize::MAX {
                    return;
                }
                read += rows;
                checked += 1;
            }
        }
        eprintln!("{checked} mutants, {read} rows read");
        assert!(
            checked > 1000 && read > 100_000,
            "{checked} mutants, {read} rows read"
        );
    }

    fn table_files(root: &std::path::Path) -> Vec<std::path::PathBuf> {
        let mut files = Vec::new();
        let mut folders = vec![root.join("data"), root.join("tests/fixtures")];
        while let Some(folder) = folders.pop() {
            for entry in std::fs::read_dir(&folder).unwrap() {
                let path = entry.unwrap().path();
                if path.is_dir() {
                    folders.push(path);
                } else if path
                    .extension()
                    .is_some_and(|e| e == "sto" || e == "mot" || e == "csv")
                {
                    files.push(path);
                }
            }
        }
        files.sort();
        files
    }
}
