//! Reflection v1 and v1alpha both list the RewardService and Health, and describe
//! the API's file, so grpcurl (which speaks v1alpha up to 1.8) can explore it.

use crate::common;

use tokio_stream::StreamExt as _;

// v1 and v1alpha have the same messages in different modules: the macros serve both.

/// The reply stream of ServerReflectionInfo (of API `$version`) to requests of the
/// `MessageRequest` variants given.
macro_rules! reflection_replies {
    ($version:ident, $server:expr, $($variant:ident($argument:expr)),+ $(,)?) => {{
        use tonic_reflection::pb::$version::ServerReflectionRequest;
        use tonic_reflection::pb::$version::server_reflection_client::ServerReflectionClient;
        use tonic_reflection::pb::$version::server_reflection_request::MessageRequest;
        let mut client = ServerReflectionClient::new(common::channel($server).await);
        let requests = vec![$(ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::$variant($argument)),
        }),+];
        let replies = client.server_reflection_info(tokio_stream::iter(requests)).await;
        replies.unwrap().into_inner()
    }};
}

/// Asserts that the next reply of `$replies` (of API `$version`) lists the
/// RewardService, Health and `$reflection`.
macro_rules! assert_lists_services {
    ($version:ident, $replies:expr, $reflection:expr) => {{
        use tonic_reflection::pb::$version::server_reflection_response::MessageResponse;
        let Some(MessageResponse::ListServicesResponse(list)) =
            $replies.next().await.unwrap().unwrap().message_response
        else {
            panic!("expected a service list");
        };
        let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
        for expected in [
            "t2reward.v1.RewardService",
            "grpc.health.v1.Health",
            $reflection,
        ] {
            assert!(
                names.iter().any(|n| n == expected),
                "{expected} missing from {names:?}"
            );
        }
    }};
}

#[tokio::test]
async fn reflection_v1_lists_services_and_files() {
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;

    let server = common::start().await;
    let mut replies = reflection_replies!(
        v1,
        &server,
        ListServices(String::new()),
        FileContainingSymbol("t2reward.v1.RewardService".into()),
    );
    assert_lists_services!(v1, replies, "grpc.reflection.v1.ServerReflection");

    let Some(MessageResponse::FileDescriptorResponse(files)) =
        replies.next().await.unwrap().unwrap().message_response
    else {
        panic!("expected the file descriptor of the RewardService");
    };
    use prost::Message as _;
    let file = prost_types::FileDescriptorProto::decode(files.file_descriptor_proto[0].as_slice())
        .unwrap();
    assert_eq!(file.package(), "t2reward.v1");
    let methods: Vec<&str> = file.service[0].method.iter().map(|m| m.name()).collect();
    assert_eq!(
        methods,
        [
            "OpenEpisode",
            "StreamFrames",
            "PushFrames",
            "StepBatch",
            "OpenEpisodes",
            "Recheck",
            "GetEpisode",
            "CloseEpisode"
        ]
    );
    server.shutdown().await;
}

#[tokio::test]
async fn reflection_v1alpha_lists_services() {
    let server = common::start().await;
    let mut replies = reflection_replies!(v1alpha, &server, ListServices(String::new()));
    assert_lists_services!(v1alpha, replies, "grpc.reflection.v1alpha.ServerReflection");
    server.shutdown().await;
}
