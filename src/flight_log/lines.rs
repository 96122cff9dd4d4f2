//! Lines of a flight log as the CSV reader should count them: every line end read as LF, and
//! no line without end.

/// The longest line a flight log may have (bytes): a row of its 18 numbers takes about 150. A
/// file with no line end (a device, a binary) is an error, not an unbounded read.
pub(super) const MAX_LINE_BYTES: usize = 1 << 20;

/// `inner` with each line end read as LF (CRLF, and a lone CR as old exporters write it), and
/// no line longer than [`MAX_LINE_BYTES`]. The CSV reader takes any of them, but counts lines by
/// their LFs and takes a record's position before the LF that ends the line above it: in a
/// CRLF file it names a line one short, in a CR one line 1. Real exports are CRLF, and an error
/// must name the line an editor shows.
pub(super) struct CrlfAsLf<R> {
    inner: R,
    /// The line being read (1-based) and its bytes so far.
    line: usize,
    line_bytes: usize,
    raw: Vec<u8>,
    out: Vec<u8>,
    at: usize,
    /// The last byte read was a CR (read as LF): an LF right after it ends no other line.
    after_cr: bool,
    eof: bool,
    /// A line too long, reported once the bytes before it are read.
    too_long: Option<std::io::Error>,
}

impl<R: std::io::Read> CrlfAsLf<R> {
    pub(super) fn new(inner: R) -> Self {
        Self {
            inner,
            line: 1,
            line_bytes: 0,
            raw: vec![0; 64 * 1024],
            out: Vec::with_capacity(64 * 1024),
            at: 0,
            after_cr: false,
            eof: false,
            too_long: None,
        }
    }

    fn refill(&mut self) -> std::io::Result<()> {
        self.out.clear();
        self.at = 0;
        let n = loop {
            match self.inner.read(&mut self.raw) {
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                r => break r?,
            }
        };
        if n == 0 {
            self.eof = true;
            return Ok(());
        }
        for &b in &self.raw[..n] {
            let after_cr = std::mem::replace(&mut self.after_cr, b == b'\r');
            match b {
                b'\n' if after_cr => continue,
                b'\n' | b'\r' => {
                    self.out.push(b'\n');
                    self.line += 1;
                    self.line_bytes = 0;
                }
                _ => {
                    self.out.push(b);
                    self.line_bytes += 1;
                    if self.line_bytes > MAX_LINE_BYTES {
                        self.too_long = Some(std::io::Error::new(
                            std::io::ErrorKind::InvalidData,
                            format!(
                                "line {} is longer than {MAX_LINE_BYTES} bytes: not a CSV flight log",
                                self.line
                            ),
                        ));
                        self.eof = true;
                        return Ok(());
                    }
                }
            }
        }
        Ok(())
    }
}

impl<R: std::io::Read> std::io::Read for CrlfAsLf<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        while self.at == self.out.len() && !self.eof {
            self.refill()?;
        }
        if self.at == self.out.len()
            && let Some(e) = self.too_long.take()
        {
            return Err(e);
        }
        let n = (self.out.len() - self.at).min(buf.len());
        buf[..n].copy_from_slice(&self.out[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}
