//! A read-only Zarr store behind plain HTTP (`http://host:port/path/NAME.ome.zarr`), as object
//! storage serves chunks: each key is a GET of its URL through `ureq`, 404 means absent. No TLS
//! is built in. Pure CPU.

use std::io::Read;
use std::time::Duration;
use zarrs::storage::byte_range::{extract_byte_ranges, ByteRangeIterator};
use zarrs::storage::{
    Bytes, MaybeBytes, MaybeBytesIterator, ReadableStorageTraits, StorageError, StoreKey,
};

/// The largest value one GET may return (a chunk or a metadata document), so that a wrong URL
/// cannot make a giant allocation.
const MAX_VALUE: u64 = 1 << 30;

pub struct HttpStore {
    base: String,
    agent: ureq::Agent,
}

impl HttpStore {
    pub fn new(url: &str) -> Result<HttpStore, String> {
        if !url.starts_with("http://") {
            return Err("only http:// URLs are read (no TLS is built in)".into());
        }
        let agent = ureq::AgentBuilder::new()
            .timeout_connect(Duration::from_secs(10))
            .timeout_read(Duration::from_secs(60))
            .build();
        Ok(HttpStore {
            base: url.trim_end_matches('/').to_string(),
            agent,
        })
    }

    fn fetch(&self, key: &StoreKey) -> Result<MaybeBytes, StorageError> {
        let url = format!("{}/{}", self.base, key.as_str());
        match self.agent.get(&url).call() {
            Ok(response) => {
                let mut body = Vec::new();
                response
                    .into_reader()
                    .take(MAX_VALUE + 1)
                    .read_to_end(&mut body)
                    .map_err(|e| StorageError::Other(format!("{url}: {e}")))?;
                if body.len() as u64 > MAX_VALUE {
                    return Err(StorageError::Other(format!("{url}: over 1 GiB")));
                }
                Ok(Some(Bytes::from(body)))
            }
            Err(ureq::Error::Status(404, _)) => Ok(None),
            Err(e) => Err(StorageError::Other(format!("{url}: {e}"))),
        }
    }
}

impl ReadableStorageTraits for HttpStore {
    fn get(&self, key: &StoreKey) -> Result<MaybeBytes, StorageError> {
        self.fetch(key)
    }

    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        let Some(bytes) = self.fetch(key)? else {
            return Ok(None);
        };
        let ranges: Vec<_> = byte_ranges.collect();
        let parts = extract_byte_ranges(&bytes, ranges.into_iter())
            .map_err(|e| StorageError::Other(format!("{}: {e}", key.as_str())))?;
        Ok(Some(Box::new(
            parts.into_iter().map(|p| Ok(Bytes::from(p))),
        )))
    }

    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        Ok(self.fetch(key)?.map(|b| b.len() as u64))
    }

    fn supports_get_partial(&self) -> bool {
        false
    }
}
