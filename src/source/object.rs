//! A read-only Zarr store in object storage (`s3://bucket/path`, `gs://bucket/path`,
//! `az://container/path`) through Apache Arrow's `object_store`: a key is a GET of its object,
//! a part of one a range GET, a size a HEAD; NotFound means absent. Credentials come from each
//! cloud's standard environment variables (object_store's `from_env`) and, for S3, the profile
//! in `~/.aws/credentials`; with none, public buckets are read anonymously. The deadlines and
//! retries are `HttpOptions`'s, handed to object_store's client and retry policy, and every
//! request is counted in `HttpActivity`. Pure CPU.

use super::http::{one_request_per_range, HttpActivity, HttpOptions};
use object_store::aws::AmazonS3ConfigKey;
use object_store::azure::AzureConfigKey;
use object_store::gcp::GoogleConfigKey;
use object_store::path::Path as ObjectPath;
use object_store::{
    BackoffConfig, ClientConfigKey, GetOptions, GetRange, ObjectStore, ObjectStoreExt, RetryConfig,
};
use std::sync::{Arc, Once};
use std::time::Duration;
use zarrs::storage::byte_range::{ByteRange, ByteRangeIterator};
use zarrs::storage::{
    MaybeBytes, MaybeBytesIterator, ReadableStorageTraits, StorageError, StoreKey,
};

/// The largest value one GET may return, as for HTTP stores.
const MAX_VALUE: u64 = 1 << 30;

/// Whether `spec` names a store in object storage.
pub fn is_object_url(spec: &str) -> bool {
    ["s3://", "gs://", "az://"]
        .iter()
        .any(|p| spec.starts_with(p))
}

pub struct ObjectStorage {
    url: String,
    store: Arc<dyn ObjectStore>,
    prefix: ObjectPath,
    runtime: tokio::runtime::Runtime,
    activity: Arc<HttpActivity>,
}

impl ObjectStorage {
    pub fn new(url: &str, options: &HttpOptions) -> Result<ObjectStorage, String> {
        install_crypto_provider();
        let (scheme, rest) = url.split_once("://").ok_or("not an object store URL")?;
        let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
        if bucket.is_empty() {
            return Err(format!("{url}: no bucket"));
        }
        // As configuration keys, laid over what the environment says (AWS_ALLOW_HTTP, a
        // proxy, …): client options would replace all of it.
        let client = [
            (ClientConfigKey::ConnectTimeout, options.connect),
            (ClientConfigKey::Timeout, options.request),
        ]
        .map(|(key, d)| (key, humantime::format_duration(d).to_string()));
        let retry = RetryConfig {
            backoff: BackoffConfig {
                init_backoff: Duration::from_millis(250),
                max_backoff: Duration::from_secs(8),
                base: 2.0,
            },
            max_retries: options.retries as usize,
            retry_timeout: options.request * (options.retries + 1),
        };
        let root = format!("{scheme}://{bucket}");
        let store = build(scheme, &root, client, retry)?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("volslice-object-store")
            .enable_all()
            .build()
            .map_err(|e| format!("no runtime for the object store: {e}"))?;
        Ok(ObjectStorage {
            url: url.trim_end_matches('/').to_string(),
            store,
            prefix: ObjectPath::from(prefix.trim_end_matches('/')),
            runtime,
            activity: options.activity.clone(),
        })
    }

    fn path(&self, key: &StoreKey) -> ObjectPath {
        key.as_str()
            .split('/')
            .fold(self.prefix.clone(), |path, part| path.join(part))
    }

    /// `range` of `key` (all of it for `None`), counted in the activity; `None` where absent.
    fn get_range(
        &self,
        key: &StoreKey,
        range: Option<GetRange>,
    ) -> Result<MaybeBytes, StorageError> {
        let path = self.path(key);
        let id = self.activity.begin(key.as_str());
        let result = self.runtime.block_on(async {
            let options = GetOptions {
                range,
                ..GetOptions::default()
            };
            let got = self.store.get_opts(&path, options).await?;
            if got.range.end - got.range.start > MAX_VALUE {
                return Ok(Err(format!(
                    "{} bytes, over 1 GiB",
                    got.range.end - got.range.start
                )));
            }
            got.bytes().await.map(Ok)
        });
        let result = match result {
            Ok(Ok(bytes)) => {
                self.activity.progress(id, bytes.len());
                Ok(Some(bytes))
            }
            Ok(Err(reason)) => Err(self.error(key, reason)),
            Err(object_store::Error::NotFound { .. }) => Ok(None),
            Err(e) => Err(self.error(key, e.to_string())),
        };
        self.activity.end(id);
        result
    }

    fn error(&self, key: &StoreKey, reason: String) -> StorageError {
        // object_store says how often it retried; the flags that bound it are ours.
        let flags = match reason.contains(" retries") {
            true => " (--http-retries, --http-timeout)",
            false => "",
        };
        StorageError::Other(format!("{}/{}: {reason}{flags}", self.url, key.as_str()))
    }
}

/// The store of `scheme` for the bucket `root`, from the environment's credentials; anonymous
/// where it holds none.
fn build(
    scheme: &str,
    root: &str,
    client: [(ClientConfigKey, String); 2],
    retry: RetryConfig,
) -> Result<Arc<dyn ObjectStore>, String> {
    // The three builders share no trait: the same steps, written once.
    macro_rules! finish {
        ($builder:expr, $key:path, $anonymous:expr) => {{
            let mut builder = $builder;
            say_anonymous($anonymous, root);
            for (key, value) in client {
                builder = builder.with_config($key(key), value);
            }
            builder
                .with_url(root)
                .with_skip_signature($anonymous)
                .with_retry(retry)
                .build()
                .map(|s| Arc::new(s) as Arc<dyn ObjectStore>)
        }};
    }
    let built = match scheme {
        "s3" => {
            let mut builder = object_store::aws::AmazonS3Builder::from_env();
            let profile = super::aws_profile::credentials();
            if let Some(p) = &profile {
                builder = builder
                    .with_access_key_id(&p.access_key_id)
                    .with_secret_access_key(&p.secret_access_key);
                if let Some(token) = &p.session_token {
                    builder = builder.with_token(token);
                }
                if let Some(region) = &p.region {
                    builder = builder.with_region(region);
                }
            }
            let anonymous = profile.is_none()
                && !env_has(&[
                    "AWS_ACCESS_KEY_ID",
                    "AWS_WEB_IDENTITY_TOKEN_FILE",
                    "AWS_CONTAINER_CREDENTIALS_RELATIVE_URI",
                    "AWS_CONTAINER_CREDENTIALS_FULL_URI",
                ]);
            finish!(builder, AmazonS3ConfigKey::Client, anonymous)
        }
        "gs" => {
            let anonymous = !env_has(&[
                "GOOGLE_APPLICATION_CREDENTIALS",
                "GOOGLE_SERVICE_ACCOUNT",
                "GOOGLE_SERVICE_ACCOUNT_PATH",
                "GOOGLE_SERVICE_ACCOUNT_KEY",
            ]);
            let builder = object_store::gcp::GoogleCloudStorageBuilder::from_env();
            finish!(builder, GoogleConfigKey::Client, anonymous)
        }
        "az" => {
            let anonymous = !env_has(&[
                "AZURE_STORAGE_ACCOUNT_KEY",
                "AZURE_STORAGE_ACCESS_KEY",
                "AZURE_STORAGE_SAS_KEY",
                "AZURE_STORAGE_TOKEN",
                "AZURE_CLIENT_SECRET",
                "AZURE_FEDERATED_TOKEN_FILE",
                "AZURE_STORAGE_USE_EMULATOR",
            ]);
            let builder = object_store::azure::MicrosoftAzureBuilder::from_env();
            finish!(builder, AzureConfigKey::Client, anonymous)
        }
        other => return Err(format!("{other}:// is not an object store this reads")),
    };
    built.map_err(|e| format!("{root}: {e}"))
}

fn env_has(names: &[&str]) -> bool {
    names
        .iter()
        .any(|n| std::env::var_os(n).is_some_and(|v| !v.is_empty()))
}

fn say_anonymous(anonymous: bool, root: &str) {
    if anonymous {
        log::info!("{root}: no credentials in the environment or a profile: reading it anonymously, as a public bucket");
    }
}

/// reqwest is built without a crypto provider (so that it does not bring aws-lc's C build):
/// rustls's ring provider is made the process's default once.
fn install_crypto_provider() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // ring, as for HTTPS stores (http.rs says why); an error means one is installed.
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
    });
}

impl ReadableStorageTraits for ObjectStorage {
    fn get(&self, key: &StoreKey) -> Result<MaybeBytes, StorageError> {
        self.get_range(key, None)
    }

    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        one_request_per_range(byte_ranges, |range| {
            let range = match range {
                ByteRange::FromStart(start, Some(length)) => {
                    GetRange::Bounded(start..start + length)
                }
                ByteRange::FromStart(start, None) => GetRange::Offset(start),
                ByteRange::Suffix(length) => GetRange::Suffix(length),
            };
            self.get_range(key, Some(range))
        })
    }

    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        let path = self.path(key);
        let id = self.activity.begin(key.as_str());
        let head = self.runtime.block_on(self.store.head(&path));
        self.activity.end(id);
        match head {
            Ok(meta) => Ok(Some(meta.size)),
            Err(object_store::Error::NotFound { .. }) => Ok(None),
            Err(e) => Err(self.error(key, e.to_string())),
        }
    }

    fn supports_get_partial(&self) -> bool {
        true
    }
}
