//! Text tables read a block at a time: the head (header and label row) first, then the data
//! rows, each block parsed straight into the columns. A file's text is never held whole — the
//! memory a read needs is its numbers and one block — and the block's memory is reused, so
//! the kernel is not asked for fresh pages for every megabyte of text.

use crate::error::{Error, Result};
use crate::text::{parse_block, Columns, RowFormat};
use std::io::Read;
use std::path::Path;

/// Data bytes read at a time (a line longer than this is read whole all the same).
const BLOCK_BYTES: usize = 4 << 20;

/// Data bytes of the first block: the first is read before any parsing can start, so a small
/// one lets the rest of a file of a few megabytes be read while it is parsed.
const FIRST_BLOCK_BYTES: usize = 1 << 20;

/// Head bytes read at a time: headers are a few lines.
const HEAD_BYTES: usize = 64 << 10;

/// A source of text read in blocks.
pub(crate) struct Blocks<R> {
    reader: R,
    /// Bytes read; those before `start` are consumed.
    buffer: Vec<u8>,
    start: usize,
    /// Whether the source has no more bytes than `buffer` holds.
    at_end: bool,
    /// The source's length in bytes, when known (a file's): the columns are sized from it once.
    length: Option<u64>,
    /// Bytes consumed and dropped from `buffer` before its first byte.
    dropped: u64,
    /// Data bytes read at a time.
    block_bytes: usize,
    /// The rows the head says follow (a .sto's `nRows`, a Delsys export's points), if any.
    rows_said: Option<usize>,
    /// The first block of rows, where kept.
    first_block: Option<Vec<u8>>,
    keep_first_block: bool,
}

impl Blocks<std::fs::File> {
    /// The file at `path`, to be read.
    pub fn open(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, &e))?;
        let length = file.metadata().ok().map(|m| m.len());
        Ok(Blocks::new(file, length))
    }
}

impl<R: Read> Blocks<R> {
    pub fn new(reader: R, length: Option<u64>) -> Self {
        Blocks {
            reader,
            buffer: Vec::new(),
            start: 0,
            at_end: false,
            length,
            dropped: 0,
            block_bytes: BLOCK_BYTES,
            rows_said: None,
            first_block: None,
            keep_first_block: false,
        }
    }

    /// Keep a copy of the first block of rows that [`Blocks::rows`] parses: a Delsys export's
    /// time cells off the clock by more than a millionth, printed with 7 decimals in its
    /// first rows, are checked on their text.
    pub fn keep_first_block(&mut self) {
        self.keep_first_block = true;
    }

    /// The first block of rows kept (whole lines), where it is text.
    pub fn first_block(&self) -> Option<&str> {
        std::str::from_utf8(self.first_block.as_deref()?).ok()
    }

    /// The rows the head says follow: the columns are sized to them where the first block's
    /// bytes per row do not say otherwise (the head may be stale, and a row count is no
    /// reason to allocate more than the text can hold).
    pub fn rows_said(&mut self, rows: Option<usize>) {
        self.rows_said = rows;
    }

    /// Read data in blocks of `bytes` (tests: many blocks from a small text).
    #[cfg(test)]
    pub fn in_blocks_of(mut self, bytes: usize) -> Self {
        self.block_bytes = bytes;
        self
    }

    /// Read until `want` unconsumed bytes are held, or the source ends. Consumed bytes are
    /// dropped first (what is left of a block is a part of one line).
    fn fill(&mut self, path: &Path, want: usize) -> Result<()> {
        if self.start > 0 {
            self.buffer.drain(..self.start);
            self.dropped += self.start as u64;
            self.start = 0;
        }
        while !self.at_end && self.buffer.len() < want {
            let more = want - self.buffer.len();
            self.buffer.reserve(more);
            let read = (&mut self.reader)
                .take(more as u64)
                .read_to_end(&mut self.buffer)
                .map_err(|e| Error::io(path, &e))?;
            if read < more {
                self.at_end = true;
            }
        }
        Ok(())
    }

    /// The unconsumed bytes up to the last line end held, or all of them at the source's end.
    fn whole_lines(&self) -> &[u8] {
        let held = &self.buffer[self.start..];
        if self.at_end {
            held
        } else {
            memchr::memrchr(b'\n', held).map_or(&held[..0], |k| &held[..k + 1])
        }
    }

    /// Skip `prefix` where the source starts with it (a byte-order mark).
    pub fn skip(&mut self, path: &Path, prefix: &[u8]) -> Result<()> {
        self.fill(path, prefix.len())?;
        if self.buffer[self.start..].starts_with(prefix) {
            self.start += prefix.len();
        }
        Ok(())
    }

    /// Whether nothing but white space is left (nothing is consumed).
    pub fn only_space_left(&mut self, path: &Path) -> Result<bool> {
        let mut want = HEAD_BYTES;
        loop {
            self.fill(path, want)?;
            if !self.buffer[self.start..]
                .iter()
                .all(u8::is_ascii_whitespace)
            {
                return Ok(false);
            }
            if self.at_end {
                return Ok(true);
            }
            want *= 2;
        }
    }

    /// The head of the text: `parse` is given the whole lines read so far and whether they
    /// are all the source holds, and returns what it read and how many bytes that took, or
    /// None while it needs more lines (it must decide at the end).
    pub fn head<T>(
        &mut self,
        path: &Path,
        mut parse: impl FnMut(&[u8], bool) -> Result<Option<(T, usize)>>,
    ) -> Result<T> {
        let mut want = HEAD_BYTES;
        loop {
            self.fill(path, want)?;
            if let Some((head, used)) = parse(self.whole_lines(), self.at_end)? {
                self.start += used;
                return Ok(head);
            }
            if self.at_end {
                return Err(Error::in_file(path, "cannot find the table's header"));
            }
            want = 2 * (self.buffer.len() - self.start).max(HEAD_BYTES);
        }
    }

    /// The data rows from here to the end (their first line is file line `first_line`),
    /// parsed a block at a time into columns ([`parse_block`]). The next block is read while
    /// this one is parsed, into a second buffer that the two then take turns with.
    pub fn rows(&mut self, format: &RowFormat<'_>, first_line: usize) -> Result<Columns>
    where
        R: Send,
    {
        // On a thread of the pool: each block's join and parallel passes are then handed out
        // there, and this thread waits once, not once per block.
        rayon::scope(|_| self.rows_on_a_worker(format, first_line))
    }

    fn rows_on_a_worker(&mut self, format: &RowFormat<'_>, first_line: usize) -> Result<Columns>
    where
        R: Send,
    {
        let mut out = Columns::new(format.labels.len());
        let mut spare: Vec<u8> = Vec::new();
        let mut line = first_line;
        let mut sized = false;
        let mut first_block = None;
        self.fill(format.path, FIRST_BLOCK_BYTES.min(self.block_bytes))?;
        while self.buffer.len() > self.start {
            let held = &self.buffer[self.start..];
            let whole = if self.at_end {
                held.len()
            } else {
                memchr::memrchr(b'\n', held).map_or(0, |k| k + 1)
            };
            if whole == 0 {
                // One line longer than the block: read on to its end.
                let want = 2 * held.len();
                self.fill(format.path, want)?;
                continue;
            }
            let (block, rest) = held.split_at(whole);
            if !sized && self.keep_first_block {
                first_block = Some(block.to_vec());
            }
            if !sized {
                // The rows to come, from this block's lines per byte (2 % more: later rows are
                // a little longer as time gains digits), so that the columns are allocated
                // once, before any is written, instead of growing.
                sized = true;
                if let Some(length) = self.length {
                    let left = length.saturating_sub(self.dropped + self.start as u64) as f64;
                    let lines = memchr::memchr_iter(b'\n', block).count() + 1;
                    let estimate = (1.02 * left * lines as f64 / whole as f64) as usize + 16;
                    // A Delsys export's first rows hold its slower channels' cells too, so
                    // the estimate is short, and short columns are copied as they grow.
                    let rows = self
                        .rows_said
                        .filter(|&said| estimate / 2 <= said && said <= 2 * estimate)
                        .unwrap_or(estimate);
                    out.reserve(rows);
                }
            }
            let (reader, at_end, block_bytes) = (&mut self.reader, self.at_end, self.block_bytes);
            let (parsed, next_at_end) = rayon::join(
                || parse_block(format, block, line, &mut out),
                || -> std::io::Result<bool> {
                    // The next block: the rest of this one's last line, then new bytes.
                    spare.clear();
                    spare.extend_from_slice(rest);
                    if at_end {
                        return Ok(true);
                    }
                    let more = block_bytes.max(rest.len() + 1) - rest.len();
                    // Room for the whole block at once: grown by doubling as it is read, the
                    // first spare would be copied three or four times over.
                    spare.reserve(more);
                    let read = reader.take(more as u64).read_to_end(&mut spare)?;
                    Ok(read < more)
                },
            );
            line += parsed?;
            let next_at_end = next_at_end.map_err(|e| Error::io(format.path, &e))?;
            let consumed = self.dropped + (self.start + whole) as u64;
            std::mem::swap(&mut self.buffer, &mut spare);
            self.dropped = consumed;
            self.start = 0;
            self.at_end = next_at_end;
        }
        out.shrink_to_fit();
        self.first_block = first_block;
        Ok(out)
    }
}
