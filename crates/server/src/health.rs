//! `t2reward health`: a gRPC health check for container probes and scripts.

use std::process::ExitCode;

use tonic::transport::{Certificate, ClientTlsConfig, Endpoint, Identity};
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

use crate::cli::HealthArgs;

/// Asks the server at `args.addr`; exit 0 when SERVING, 1 otherwise (with the reason
/// on stderr), 2 when the address is malformed.
pub async fn check(args: HealthArgs) -> ExitCode {
    let scheme = if args.tls_ca.is_some() {
        "https"
    } else {
        "http"
    };
    let uri = if args.addr.contains("://") {
        args.addr.clone()
    } else {
        format!("{scheme}://{}", args.addr)
    };
    let mut endpoint = match Endpoint::from_shared(uri) {
        Ok(endpoint) => endpoint.connect_timeout(args.timeout).timeout(args.timeout),
        Err(error) => {
            eprintln!("t2reward health: bad address {:?}: {error}", args.addr);
            return ExitCode::from(2);
        }
    };
    if let Some(ca) = &args.tls_ca {
        let Some(pem) = read_pem(ca) else {
            return ExitCode::from(2);
        };
        let mut tls = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(pem));
        if let Some(domain) = &args.tls_domain {
            tls = tls.domain_name(domain.clone());
        }
        if let (Some(cert), Some(key)) = (&args.tls_cert, &args.tls_key) {
            let (Some(cert), Some(key)) = (read_pem(cert), read_pem(key)) else {
                return ExitCode::from(2);
            };
            tls = tls.identity(Identity::from_pem(cert, key));
        }
        endpoint = match endpoint.tls_config(tls) {
            Ok(endpoint) => endpoint,
            Err(error) => {
                eprintln!("t2reward health: TLS: {error}");
                return ExitCode::from(2);
            }
        };
    }
    let channel = match endpoint.connect().await {
        Ok(channel) => channel,
        Err(error) => {
            // tonic's own message is only "transport error"; the cause says whether the
            // connection was refused, the name did not resolve or TLS failed.
            eprintln!(
                "t2reward health: cannot connect to {}: {:#}",
                args.addr,
                anyhow::Error::new(error)
            );
            return ExitCode::FAILURE;
        }
    };
    let request = HealthCheckRequest {
        service: args.service.clone(),
    };
    match HealthClient::new(channel).check(request).await {
        Ok(response) => {
            let status = response.into_inner().status();
            println!("{}", status.as_str_name());
            if status == ServingStatus::Serving {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(status) => {
            eprintln!(
                "t2reward health: {}: {}",
                crate::metrics::code_label(status.code()),
                status.message()
            );
            ExitCode::FAILURE
        }
    }
}

/// The PEM file's bytes, or `None` after saying on stderr why it cannot be read.
fn read_pem(path: &std::path::Path) -> Option<Vec<u8>> {
    match std::fs::read(path) {
        Ok(pem) => Some(pem),
        Err(error) => {
            eprintln!("t2reward health: {}: {error}", path.display());
            None
        }
    }
}
