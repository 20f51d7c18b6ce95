//! The data rows of a text table read many cells at a time, where the processor allows it
//! (x86-64 with AVX2, checked at run time): the hot loop of reading every .sto, .mot and CSV.
//!
//! Two passes over a chunk of whole lines. The first finds every separator and line end,
//! 32 bytes at a time, into a list of positions; with each cell's start and length known
//! beforehand the cells no longer wait on one another. The second reads the cells two at a
//! time in one 256-bit register. A cell's *shape* — which of its bytes are not digits and
//! what they are (`-`, `.`, `e`, spaces), and its length — decides everything but the
//! digits: where the significand's digits are, how many follow the point, where the
//! exponent's digits are, the signs. Shapes repeat (a file holds a few dozen), so each is
//! worked out once, by a plain byte-by-byte reading, and kept in a small table; a cell then
//! costs a table lookup, two byte shuffles that line its digits up, and three multiply-add
//! steps that turn sixteen digits into an integer. The value is Clinger's exact fast path
//! (a significand up to 2^53 times or divided by an exact power of ten up to 10^22): one
//! correctly rounded operation, the same f64 as `str::parse`.
//!
//! Anything else — a row with another number of cells, a cell longer than 16 bytes, a gap,
//! `NaN`, a number past the fast path, the last bytes of a chunk — is left to the row-by-row
//! reader of `text.rs` (this returns where it stopped), so its results and its errors are
//! those of that reader.

use crate::text::{Columns, POWERS_OF_TEN};

/// The cells of a chunk's rows, read where they are plain numbers.
pub(crate) struct FastRows<'a> {
    text: &'a [u8],
    separator: u8,
    n_columns: usize,
    /// Where every separator and line end of `text` is, and every line end.
    ends: Vec<u32>,
    line_ends: Vec<u32>,
    shapes: Vec<Shape>,
    /// Reads in a row that stopped at once. Past a few (a column of NaN, cells too long)
    /// the rows are left to the row-by-row reader, and only one read in 64 tries again (the
    /// rows may change: NaN only at the start of a recording).
    fruitless: usize,
}

/// Whether the vector reader is used where the processor allows (tests compare it with the
/// row-by-row reader by turning it off).
pub(crate) static ENABLED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

impl<'a> FastRows<'a> {
    /// A reader of `text` (whole lines) whose rows hold `n_columns` cells separated by
    /// `separator`; None where this processor has no AVX2 and BMI2, or the text is too long
    /// for 32-bit positions.
    pub fn new(text: &'a [u8], separator: u8, n_columns: usize) -> Option<FastRows<'a>> {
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
                // This thread's buffers from its last chunk, if any: fresh pages for every
                // block cost more than the reading.
                let (mut ends, mut line_ends, mut shapes) = SPARE.take();
                // SAFETY: the processor has the features the function is compiled for.
                unsafe { avx2::cell_ends(text, separator, &mut ends, &mut line_ends) };
                // A shape's key decides it wholly: those worked out before stay right.
                shapes.resize(SHAPE_SLOTS, NO_SHAPE);
                return Some(FastRows {
                    text,
                    separator,
                    n_columns,
                    ends,
                    line_ends,
                    shapes,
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
    pub fn read(&mut self, from: usize, line: usize, out: &mut Columns) -> (usize, usize) {
        if self.fruitless > 64 && !self.fruitless.is_multiple_of(64) {
            self.fruitless += 1;
            return (from, line);
        }
        let next = self.ends.partition_point(|&end| (end as usize) < from);
        let next_line = self.line_ends.partition_point(|&end| (end as usize) < from);
        // SAFETY: `new` made this reader only where the processor has the features.
        #[cfg(target_arch = "x86_64")]
        let (stop, stop_line) =
            unsafe { avx2::read_rows(self, from, (next, next_line), line, out) };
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
    /// The positions and shapes of this thread's last chunk, kept for its next.
    static SPARE: std::cell::Cell<(Vec<u32>, Vec<u32>, Vec<Shape>)> =
        const { std::cell::Cell::new((Vec::new(), Vec::new(), Vec::new())) };
}

impl Drop for FastRows<'_> {
    fn drop(&mut self) {
        SPARE.set((
            std::mem::take(&mut self.ends),
            std::mem::take(&mut self.line_ends),
            std::mem::take(&mut self.shapes),
        ));
    }
}

/// A cell's shape: its bytes that are not digits and its length, and what follows from them.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Shape {
    /// The cell's 16 bytes less b'0' with digits as 0 (no other byte is) and bytes past its
    /// end as 0.
    low: u64,
    high: u64,
    length: u32,
    /// Whether the shape is a plain number the fast path reads.
    valid: bool,
    /// Digits after the decimal point (the significand's power of ten).
    fraction_digits: i32,
    /// The sign bit of the value (bit 63), or 0.
    sign_bit: u64,
    /// -1 where the exponent is negative, else 0.
    exponent_negative: i32,
    /// Byte shuffles that put the significand's digits (the point left out), and the
    /// exponent's, at the end of 16 bytes; -128 gives a zero byte.
    significand_shuffle: [i8; 16],
    exponent_shuffle: [i8; 16],
}

const NO_SHAPE: Shape = Shape {
    low: u64::MAX,
    high: u64::MAX,
    length: u32::MAX,
    valid: false,
    fraction_digits: 0,
    sign_bit: 0,
    exponent_negative: 0,
    significand_shuffle: [-128; 16],
    exponent_shuffle: [-128; 16],
};

/// Slots in the table of shapes (a power of two).
const SHAPE_SLOTS: usize = 1024;

#[inline(always)]
fn slot_of(low: u64, high: u64, length: u32) -> usize {
    let mixed = low ^ high.rotate_left(23) ^ u64::from(length);
    (mixed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 54) as usize & (SHAPE_SLOTS - 1)
}

/// Work out a shape: `[spaces][sign]digits[.digits][(e|E)[sign]digits(1–3)][spaces]` with
/// at least one significand digit; anything else is not valid.
fn shape_of(low: u64, high: u64, length: u32) -> Shape {
    // The cell with every digit written as '0'.
    let mut bytes = [0u8; 16];
    bytes[..8].copy_from_slice(&low.to_le_bytes());
    bytes[8..].copy_from_slice(&high.to_le_bytes());
    for byte in &mut bytes {
        *byte = byte.wrapping_add(b'0');
    }
    let end = length as usize;
    let mut shape = Shape {
        low,
        high,
        length,
        ..NO_SHAPE
    };
    if end > 16 {
        return shape;
    }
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
    let mut significand_digits = 0;
    while i < end && (is_digit(i) || (bytes[i] == b'.' && point.is_none())) {
        if is_digit(i) {
            significand_digits += 1;
        } else {
            point = Some(i);
        }
        i += 1;
    }
    let significand_end = i;
    if significand_digits == 0 {
        return shape;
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
            return shape;
        }
        exponent = start..i;
    }
    while i < end && bytes[i] == b' ' {
        i += 1;
    }
    if i != end {
        return shape;
    }
    // Right-aligned: the last digit in byte 15. The bytes before the significand (spaces, a
    // sign) are zero digits once non-digits are zeroed, so they may come along.
    let mut to = 16;
    for from in (0..significand_end).rev() {
        if Some(from) != point {
            to -= 1;
            shape.significand_shuffle[to] = from as i8;
        }
    }
    let mut to = 16;
    for from in exponent.rev() {
        to -= 1;
        shape.exponent_shuffle[to] = from as i8;
    }
    shape.fraction_digits = point.map_or(0, |p| (significand_end - p - 1) as i32);
    shape.sign_bit = u64::from(negative) << 63;
    shape.exponent_negative = -i32::from(exponent_negative);
    shape.valid = true;
    shape
}

/// The value of a cell of `shape` whose digits spell `significand` and `exponent`, and
/// whether the fast path gives it exactly.
#[inline(always)]
fn value_of(shape: &Shape, significand: u64, exponent: i32) -> (f64, bool) {
    let power =
        ((exponent ^ shape.exponent_negative) - shape.exponent_negative) - shape.fraction_digits;
    let exact = shape.valid & (significand <= 1 << 53) & ((power + 22) as u32 <= 44);
    let digits = significand as f64;
    let divided = digits / POWERS_OF_TEN[(-power).clamp(0, 22) as usize];
    let multiplied = digits * POWERS_OF_TEN[power.clamp(0, 22) as usize];
    let magnitude = std::hint::select_unpredictable(power < 0, divided, multiplied);
    (f64::from_bits(magnitude.to_bits() | shape.sign_bit), exact)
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
        (mut next, mut next_line): (usize, usize),
        first_line: usize,
        out: &mut Columns,
    ) -> (usize, usize) {
        let FastRows {
            text,
            separator,
            n_columns,
            ref ends,
            ref line_ends,
            ref mut shapes,
            ..
        } = *rows;
        let n = n_columns;
        // Where an odd row's last value is written a second time.
        let mut spill = vec![0.0f64; BATCH_ROWS];
        let mut targets: Vec<*mut f64> = Vec::with_capacity(n + 1);
        let mut start = from;
        let mut line = first_line;
        loop {
            // Room for a batch; past the columns' sizing, an eighth more at a time rather than
            // double (a copy of every column, and twice its memory).
            let room = BATCH_ROWS.max(out.lines.len() / 8);
            if out.lines.capacity() - out.lines.len() < BATCH_ROWS {
                out.lines.reserve_exact(room);
            }
            for column in &mut out.values {
                if column.capacity() - column.len() < BATCH_ROWS {
                    column.reserve_exact(room);
                }
            }
            let held = out.lines.len();
            targets.clear();
            targets.extend(out.values.iter_mut().map(|c| c.as_mut_ptr().add(held)));
            targets.push(spill.as_mut_ptr());
            let mut done = 0;
            let mut stopped = false;
            while done < BATCH_ROWS {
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
                    && separator == b'\t'
                    && ends.get(next + n).is_some_and(|&e| e as usize == line_end)
                    && text[nth as usize + 1..line_end]
                        .iter()
                        .all(|b| *b == b' ' || *b == b'\r');
                // Every cell is read as 16 bytes from its start.
                if !(normal || trailing_tab) || line_end + 16 > text.len() {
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
                    (begin, length.min(17) as u32)
                };
                let mut exact = true;
                let mut k = 0;
                while k < n {
                    let second = if k + 1 < n { k + 1 } else { k };
                    exact &= read_pair(
                        shapes,
                        text,
                        cell(k),
                        cell(second),
                        targets[k].add(done),
                        targets[k + 1].add(done),
                    );
                    k += 2;
                }
                if !exact {
                    stopped = true;
                    break;
                }
                out.lines.as_mut_ptr().add(held + done).write(line);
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
            // SAFETY: rows held..held + done of every column were written above, inside the
            // capacity reserved for the batch.
            out.lines.set_len(held + done);
            out.values.iter_mut().for_each(|c| c.set_len(held + done));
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
        ends.clear();
        ends.reserve(text.len() / 6 + 64);
        line_ends.clear();
        line_ends.reserve(text.len() / 64 + 64);
        let separators = _mm256_set1_epi8(separator as i8);
        let newlines = _mm256_set1_epi8(b'\n' as i8);
        let mut at = 0;
        while at + 32 <= text.len() {
            // SAFETY: 32 bytes from `at` are inside `text`.
            let bytes = _mm256_loadu_si256(text.as_ptr().add(at) as *const __m256i);
            let is_newline = _mm256_cmpeq_epi8(bytes, newlines);
            let hits = _mm256_or_si256(_mm256_cmpeq_epi8(bytes, separators), is_newline);
            write_positions(ends, at as u32, _mm256_movemask_epi8(hits) as u32, 4);
            write_positions(
                line_ends,
                at as u32,
                _mm256_movemask_epi8(is_newline) as u32,
                1,
            );
            at += 32;
        }
        for (k, &byte) in text[at..].iter().enumerate() {
            if byte == separator || byte == b'\n' {
                ends.push((at + k) as u32);
            }
            if byte == b'\n' {
                line_ends.push((at + k) as u32);
            }
        }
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
        (a, length_a): (usize, u32),
        (b, length_b): (usize, u32),
        value_a_slot: *mut f64,
        value_b_slot: *mut f64,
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
        let key = |low: u64, high: u64, length: u32| {
            (
                _bzhi_u64(low, (8 * length).min(64)),
                _bzhi_u64(high, (8 * length).saturating_sub(64)),
                length,
            )
        };
        let key_a = key(
            _mm256_extract_epi64::<0>(others) as u64,
            _mm256_extract_epi64::<1>(others) as u64,
            length_a,
        );
        let key_b = key(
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
        let (value_a, exact_a) = value_of(shape_a, significand_a, exponent_a);
        let (value_b, exact_b) = value_of(shape_b, significand_b, exponent_b);
        // SAFETY: the caller's slots.
        value_a_slot.write(value_a);
        value_b_slot.write(value_b);
        exact_a & exact_b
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

    #[test]
    fn rows_read_as_str_parse_reads_every_cell() {
        // Tabs and an odd count; commas, an even count and Windows line ends; one column
        // and OpenSim's trailing tab.
        rows_read_as_str_parse_reads(b'\t', 5, "\n", 1);
        rows_read_as_str_parse_reads(b',', 4, "\r\n", 2);
        rows_read_as_str_parse_reads(b'\t', 1, "\t\n", 3);
    }

    /// Every table of the project's real data and fixtures (OpenSim's padded cells, CSV,
    /// .mot, 17-digit numbers) read with the vector reader and without it: the same tables bit
    /// for bit, and the same errors.
    #[test]
    fn real_files_read_the_same_with_and_without_the_vector_reader() {
        use std::sync::atomic::Ordering;
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let files = table_files(&root);
        assert!(files.len() > 40, "{} files", files.len());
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
        let vector: Vec<_> = files.iter().map(|f| read(f)).collect();
        ENABLED.store(false, Ordering::Relaxed);
        let scalar: Vec<_> = files.iter().map(|f| read(f)).collect();
        ENABLED.store(true, Ordering::Relaxed);
        for ((file, vector), scalar) in files.iter().zip(&vector).zip(&scalar) {
            assert!(vector == scalar, "{} reads differently", file.display());
        }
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
        let Some(mut rows) = FastRows::new(text.as_bytes(), b'\t', 2) else {
            return;
        };
        let (mut start, mut line, mut read) = (0, 0, 0);
        while start < text.len() {
            let mut out = Columns::new(2);
            let (stop, stop_line) = rows.read(start, line, &mut out);
            read += out.lines.len();
            // The row it stopped at, as the row-by-row reader would.
            match memchr::memchr(b'\n', &text.as_bytes()[stop..]) {
                Some(end) => (start, line) = (stop + end + 1, stop_line + 1),
                None => break,
            }
        }
        // All but the NaN rows, the last (within 16 bytes of the end) and those skipped
        // while the reader waited (at most 64 between tries).
        assert!(read > 1000 - 200 - 64 - 1, "{read} rows read");
    }

    #[test]
    fn blank_and_short_lines_stop_the_reader_where_they_are() {
        let tail = "1.5\r\n".repeat(8);
        for (text, n_columns, from, rows_read) in [
            (format!("\n{tail}"), 1, 0, 0),
            (format!("\n{tail}"), 1, 1, 5),
            (format!("\r\n{tail}"), 1, 0, 0),
            (format!("2\t3\n4\n{tail}"), 2, 0, 1),
            (format!("2\t3\t\n{tail}"), 2, 0, 1),
            ("7\n".to_string(), 1, 0, 0),
        ] {
            let Some(mut rows) = FastRows::new(text.as_bytes(), b'\t', n_columns) else {
                return;
            };
            let mut out = Columns::new(n_columns);
            let (stop, line) = rows.read(from, 10, &mut out);
            assert_eq!(out.lines.len(), rows_read, "{text:?}");
            assert_eq!(line, 10 + rows_read, "{text:?}");
            assert!(stop >= from && stop <= text.len(), "{text:?}");
            // The rows read end 16 bytes or more before the text does.
            if n_columns == 1 && rows_read > 0 {
                assert!(out.values[0].iter().all(|v| *v == 1.5));
            }
        }
    }

    fn rows_read_as_str_parse_reads(separator: u8, n_columns: usize, line_end: &str, seed: u64) {
        let mut next = xorshift(0x5EED_1234_9876_ABCD ^ seed);
        let mut text = String::new();
        for _ in 0..100_000 {
            let cells: Vec<String> = (0..n_columns).map(|_| random_cell(&mut next)).collect();
            text += &cells.join(&char::from(separator).to_string());
            text += line_end;
        }
        let (read, stops) = check_reader(text.as_bytes(), separator, n_columns);
        // Most rows have some cell the fast path refuses; enough are read to count.
        eprintln!("{read} rows read, {stops} stops");
        assert!(read > 20_000, "{read} rows read, {stops} stops");
    }

    /// What each line of `text` must read as, if the reader reads it: its cells by
    /// `str::parse` (spaces trimmed; one `\r` ends a line; a tab and nothing but spaces
    /// after it end a tab-separated line), or None where a cell is not a finite number or the
    /// count is not `n_columns` (the reader must then stop there).
    fn expected_rows(text: &[u8], separator: u8, n_columns: usize) -> Vec<Option<Vec<f64>>> {
        let mut lines: Vec<&[u8]> = text.split(|b| *b == b'\n').collect();
        lines.pop(); // after the last line end
        lines
            .into_iter()
            .map(|line| {
                let line = line.strip_suffix(b"\r").unwrap_or(line);
                let mut cells: Vec<&[u8]> = line.split(|b| *b == separator).collect();
                if separator == b'\t'
                    && cells.len() == n_columns + 1
                    && cells[n_columns].iter().all(|b| *b == b' ' || *b == b'\r')
                {
                    cells.pop();
                }
                if cells.len() != n_columns {
                    return None;
                }
                cells
                    .iter()
                    .map(|cell| {
                        let cell = std::str::from_utf8(cell).ok()?.trim_matches(' ');
                        cell.parse::<f64>().ok().filter(|v| v.is_finite())
                    })
                    .collect()
            })
            .collect()
    }

    /// Read `text` with the vector reader as the row-by-row reader uses it (each row where it
    /// stops is skipped, and reading goes on after it), checking every row read against
    /// [`expected_rows`]: the rows read and the stops.
    fn check_reader(bytes: &[u8], separator: u8, n_columns: usize) -> (usize, usize) {
        let expected = expected_rows(bytes, separator, n_columns);
        let text = String::from_utf8_lossy(bytes);
        let Some(mut rows) = FastRows::new(bytes, separator, n_columns) else {
            eprintln!("no AVX2 here: nothing to check");
            return (usize::MAX, 0);
        };
        let mut start = 0;
        let mut line = 0;
        let mut read = 0;
        let mut stops = 0;
        while start < bytes.len() {
            let mut out = Columns::new(n_columns);
            rows.fruitless = 0;
            let (stop, stop_line) = rows.read(start, line, &mut out);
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
            for _ in 0..40 {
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
                let (rows, _) = check_reader(&mutant, separator, n_columns);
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
