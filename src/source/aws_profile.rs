//! The AWS CLI's shared profile (`~/.aws/credentials` and `~/.aws/config`, or
//! `AWS_SHARED_CREDENTIALS_FILE` and `AWS_CONFIG_FILE`; profile `AWS_PROFILE`, else `default`),
//! read for `s3://` stores where the environment names no keys, as the AWS CLI and boto3 do.
//! object_store reads the environment but not profiles. Pure CPU.

use ini::Ini;
use std::path::PathBuf;

/// One profile's static credentials and region.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    pub access_key_id: String,
    pub secret_access_key: String,
    pub session_token: Option<String>,
    pub region: Option<String>,
}

/// The profile's credentials, where the environment has no access key and the profile has
/// both keys; `None` otherwise (a missing or unreadable file included: the store is then read
/// as the environment says, or anonymously).
pub fn credentials() -> Option<Profile> {
    if std::env::var_os("AWS_ACCESS_KEY_ID").is_some() {
        return None;
    }
    let name = std::env::var("AWS_PROFILE").unwrap_or_else(|_| "default".into());
    let file = |variable: &str, default: &str| {
        std::env::var_os(variable).map(PathBuf::from).or_else(|| {
            std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".aws").join(default))
        })
    };
    let credentials =
        Ini::load_from_file(file("AWS_SHARED_CREDENTIALS_FILE", "credentials")?).ok()?;
    let config = file("AWS_CONFIG_FILE", "config").and_then(|f| Ini::load_from_file(f).ok());
    from_files(&credentials, config.as_ref(), &name)
}

/// Profile `name` of the two files (the config file's section is `profile NAME`, or `default`).
fn from_files(credentials: &Ini, config: Option<&Ini>, name: &str) -> Option<Profile> {
    let section = credentials.section(Some(name))?;
    let get = |key: &str| section.get(key).map(str::to_string);
    let config_section = match name {
        "default" => "default".to_string(),
        other => format!("profile {other}"),
    };
    let region = get("region").or_else(|| {
        config?
            .section(Some(config_section.as_str()))?
            .get("region")
            .map(str::to_string)
    });
    Some(Profile {
        access_key_id: get("aws_access_key_id")?,
        secret_access_key: get("aws_secret_access_key")?,
        session_token: get("aws_session_token"),
        region,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_named_profile_takes_its_keys_and_its_region_from_the_config_file() {
        let credentials = Ini::load_from_str(
            "[default]\naws_access_key_id = A\naws_secret_access_key = B\n\n\
             [lab]\naws_access_key_id = C\naws_secret_access_key = D\naws_session_token = T\n",
        )
        .unwrap();
        let config = Ini::load_from_str(
            "[default]\nregion = us-east-1\n[profile lab]\nregion = eu-west-2\n",
        )
        .unwrap();
        let lab = from_files(&credentials, Some(&config), "lab").unwrap();
        assert_eq!(
            lab,
            Profile {
                access_key_id: "C".into(),
                secret_access_key: "D".into(),
                session_token: Some("T".into()),
                region: Some("eu-west-2".into()),
            }
        );
        let default = from_files(&credentials, Some(&config), "default").unwrap();
        assert_eq!(
            (default.access_key_id.as_str(), default.region.as_deref()),
            ("A", Some("us-east-1"))
        );
        assert_eq!(from_files(&credentials, None, "missing"), None);
        let half = Ini::load_from_str("[x]\naws_access_key_id = A\n").unwrap();
        assert_eq!(
            from_files(&half, None, "x"),
            None,
            "a key without its secret"
        );
    }
}
