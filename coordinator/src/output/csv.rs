//! Every CSV the command line writes goes through the `csv` crate: RFC 4180 quoting (a field
//! holding a comma, a double quote or a line break is quoted, its quotes doubled), `\n` line
//! ends, and every record with the header's field count. Fields arrive as text already
//! formatted by the caller, so a number keeps exactly the text its writer gives it.

use anyhow::{Context, Result};

/// A CSV file built in memory, record by record.
#[derive(Debug)]
pub struct CsvText {
    w: csv::Writer<Vec<u8>>,
}

impl CsvText {
    /// A file that starts with `header`: every CSV the command line writes has its header as
    /// its first line (no comment lines; what made a file goes beside it or in its command).
    pub fn new<I, T>(header: I) -> Result<Self>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        let mut t = CsvText {
            w: csv::Writer::from_writer(Vec::new()),
        };
        t.record(header)?;
        Ok(t)
    }

    /// Appends one record (an error if its field count is not the header's).
    pub fn record<I, T>(&mut self, fields: I) -> Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.w.write_record(fields).context("CSV record")
    }

    /// The file's bytes.
    pub fn into_bytes(self) -> Result<Vec<u8>> {
        self.w
            .into_inner()
            .map_err(|e| anyhow::anyhow!("CSV: {}", e.error()))
    }

    /// The file's text.
    pub fn into_string(self) -> Result<String> {
        String::from_utf8(self.into_bytes()?).context("CSV is not UTF-8")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotes_only_what_needs_it() {
        let mut c = CsvText::new(["name", "x"]).expect("header");
        c.record(["bump, 27 km/h", "1.5e-3"]).expect("record");
        c.record(["say \"hi\"", "2"]).expect("record");
        c.record(["plain", "-0"]).expect("record");
        assert_eq!(
            c.into_string().expect("text"),
            "name,x\n\"bump, 27 km/h\",1.5e-3\n\"say \"\"hi\"\"\",2\nplain,-0\n"
        );
    }

    #[test]
    fn a_short_record_is_refused() {
        let mut c = CsvText::new(["name", "x"]).expect("header");
        assert!(c.record(["one"]).is_err());
    }
}
