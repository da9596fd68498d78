//! What an iceoryx2 error on opening a service means to a caller, matched by its variant
//! (exhaustively: a variant a new iceoryx2 adds is a compile error here, not a silent
//! "other").

use core::fmt::Debug;

use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};

use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::NotifierCreateError;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::service::port_factory::client::ClientCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;

use crate::services::IpcError;

/// The three answers a caller acts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Opening {
    /// No such service: its owner is not running.
    DoesNotExist,
    /// The service exists with other settings or types (another wire version, another
    /// build's limits).
    Incompatible,
    /// Every node slot of the service is taken (too many processes' nodes at once).
    Full,
    /// Anything else (permissions, a corrupted or dying service, resources).
    Other,
}

/// An iceoryx2 open or open-or-create error.
pub(crate) trait OpenFailure: Debug {
    fn opening(&self) -> Opening;
}

impl OpenFailure for PublishSubscribeOpenError {
    fn opening(&self) -> Opening {
        use PublishSubscribeOpenError as E;
        match self {
            E::DoesNotExist => Opening::DoesNotExist,
            E::IncompatibleTypes
            | E::IncompatibleMessagingPattern
            | E::IncompatibleAttributes
            | E::IncompatibleOverflowBehavior
            | E::DoesNotSupportRequestedMinBufferSize
            | E::DoesNotSupportRequestedMinHistorySize
            | E::DoesNotSupportRequestedMinSubscriberBorrowedSamples
            | E::DoesNotSupportRequestedAmountOfPublishers
            | E::DoesNotSupportRequestedAmountOfSubscribers
            | E::DoesNotSupportRequestedAmountOfNodes
            | E::VersionMismatch
            | E::InvalidTypeDefinition => Opening::Incompatible,
            E::Interrupt
            | E::InternalFailure
            | E::InsufficientPermissions
            | E::ServiceInCorruptedState
            | E::HangsInCreation
            | E::IsMarkedForDestruction
            | E::UnableToCreateServiceTag
            | E::UnableToAcquireTypeDefinition => Opening::Other,
            E::ExceedsMaxNumberOfNodes => Opening::Full,
        }
    }
}

impl OpenFailure for PublishSubscribeOpenOrCreateError {
    fn opening(&self) -> Opening {
        match self {
            Self::PublishSubscribeOpenError(e) => e.opening(),
            Self::PublishSubscribeCreateError(_) | Self::SystemInFlux => Opening::Other,
        }
    }
}

impl OpenFailure for EventOpenError {
    fn opening(&self) -> Opening {
        use EventOpenError as E;
        match self {
            E::DoesNotExist => Opening::DoesNotExist,
            E::IncompatibleMessagingPattern
            | E::IncompatibleAttributes
            | E::IncompatibleDeadline
            | E::IncompatibleNotifierCreatedEvent
            | E::IncompatibleNotifierDroppedEvent
            | E::IncompatibleNotifierDeadEvent
            | E::DoesNotSupportRequestedAmountOfNotifiers
            | E::DoesNotSupportRequestedAmountOfListeners
            | E::DoesNotSupportRequestedMaxEventId
            | E::DoesNotSupportRequestedAmountOfNodes
            | E::VersionMismatch => Opening::Incompatible,
            E::Interrupt
            | E::InsufficientPermissions
            | E::ServiceInCorruptedState
            | E::InternalFailure
            | E::HangsInCreation
            | E::IsMarkedForDestruction
            | E::UnableToCreateServiceTag => Opening::Other,
            E::ExceedsMaxNumberOfNodes => Opening::Full,
        }
    }
}

impl OpenFailure for EventOpenOrCreateError {
    fn opening(&self) -> Opening {
        match self {
            Self::EventOpenError(e) => e.opening(),
            Self::EventCreateError(_) | Self::SystemInFlux => Opening::Other,
        }
    }
}

impl OpenFailure for RequestResponseOpenError {
    fn opening(&self) -> Opening {
        use RequestResponseOpenError as E;
        match self {
            E::DoesNotExist => Opening::DoesNotExist,
            E::DoesNotSupportRequestedAmountOfClientRequestLoans
            | E::DoesNotSupportRequestedAmountOfActiveRequestsPerClient
            | E::DoesNotSupportRequestedResponseBufferSize
            | E::DoesNotSupportRequestedAmountOfServers
            | E::DoesNotSupportRequestedAmountOfClients
            | E::DoesNotSupportRequestedAmountOfNodes
            | E::DoesNotSupportRequestedAmountOfBorrowedResponsesPerPendingResponse
            | E::IncompatibleRequestOrResponseType
            | E::IncompatibleAttributes
            | E::IncompatibleMessagingPattern
            | E::IncompatibleOverflowBehaviorForRequests
            | E::IncompatibleOverflowBehaviorForResponses
            | E::IncompatibleBehaviorForFireAndForgetRequests
            | E::VersionMismatch
            | E::InvalidTypeDefinition => Opening::Incompatible,
            E::ExceedsMaxNumberOfNodes => Opening::Full,
            E::Interrupt
            | E::HangsInCreation
            | E::InsufficientPermissions
            | E::InternalFailure
            | E::IsMarkedForDestruction
            | E::ServiceInCorruptedState
            | E::UnableToCreateServiceTag
            | E::UnableToAcquireTypeDefinition => Opening::Other,
        }
    }
}

impl OpenFailure for RequestResponseOpenOrCreateError {
    fn opening(&self) -> Opening {
        match self {
            Self::RequestResponseOpenError(e) => e.opening(),
            Self::RequestResponseCreateError(_) | Self::SystemInFlux => Opening::Other,
        }
    }
}

/// An iceoryx2 error on creating a port: is it "every slot taken"?
pub(crate) trait PortFailure: Debug {
    fn is_full(&self) -> bool;
}

macro_rules! port_failure {
    ($t:ty, $full:ident, [$($other:ident),* $(,)?]) => {
        impl PortFailure for $t {
            fn is_full(&self) -> bool {
                match self {
                    Self::$full => true,
                    $(Self::$other)|* => false,
                }
            }
        }
    };
}

port_failure!(
    ClientCreateError,
    ExceedsMaxSupportedClients,
    [
        UnableToCreateDataSegment,
        FailedToDeployThreadsafetyPolicy,
        UnableToCreatePortTag,
        MaxActiveRequestsExceedsMaxSupportedActiveRequestsOfService,
        UnableToGenerateUniqueClientId,
    ]
);
port_failure!(
    SubscriberCreateError,
    ExceedsMaxSupportedSubscribers,
    [
        BufferSizeExceedsMaxSupportedBufferSizeOfService,
        FailedToDeployThreadsafetyPolicy,
        UnableToCreatePortTag,
        HistoryRequestExceedsHistorySizeOfService,
        HistoryRequestExceedsBufferSizeOfSubscriber,
        UnableToGenerateUniqueSubscriberId,
    ]
);
port_failure!(
    NotifierCreateError,
    ExceedsMaxSupportedNotifiers,
    [
        FailedToDeployThreadsafetyPolicy,
        UnableToCreatePortTag,
        UnableToGenerateUniqueNotifierId,
    ]
);
port_failure!(
    ListenerCreateError,
    ExceedsMaxSupportedListeners,
    [
        ResourceCreationFailed,
        FailedToDeployThreadsafetyPolicy,
        UnableToCreatePortTag,
        UnableToGenerateUniqueListenerId,
    ]
);
port_failure!(
    PublisherCreateError,
    ExceedsMaxSupportedPublishers,
    [
        UnableToCreateDataSegment,
        FailedToDeployThreadsafetyPolicy,
        UnableToCreatePortTag,
        UnableToGenerateUniquePublisherId,
    ]
);
port_failure!(
    ServerCreateError,
    ExceedsMaxSupportedServers,
    [
        UnableToCreateDataSegment,
        FailedToDeployThreadsafetyPolicy,
        UnableToCreatePortTag,
        UnableToGenerateUniqueServerId,
    ]
);

/// The [`IpcError`] of failing to open service `name`; `owner` names who should be running
/// (open only), `None` for open-or-create.
pub(crate) fn open_error(
    name: &str,
    e: &impl OpenFailure,
    owner: Option<&'static str>,
) -> IpcError {
    match e.opening() {
        Opening::DoesNotExist => IpcError::NotRunning {
            service: name.to_string(),
            owner: owner.unwrap_or("owner"),
        },
        Opening::Incompatible => IpcError::Incompatible {
            service: name.to_string(),
            detail: format!("{e:?}"),
        },
        Opening::Full => IpcError::Full {
            service: name.to_string(),
            port: "node",
            slots: None,
        },
        Opening::Other => IpcError::Service {
            service: name.to_string(),
            detail: format!("{e:?}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_errors_are_classified_by_their_innermost_variant() {
        let missing = RequestResponseOpenOrCreateError::RequestResponseOpenError(
            RequestResponseOpenError::DoesNotExist,
        );
        assert_eq!(missing.opening(), Opening::DoesNotExist);
        let other_types = PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
            PublishSubscribeOpenError::IncompatibleTypes,
        );
        assert_eq!(other_types.opening(), Opening::Incompatible);
        assert_eq!(
            EventOpenError::InsufficientPermissions.opening(),
            Opening::Other
        );
        match open_error("p/control", &missing, Some("daemon")) {
            IpcError::NotRunning { service, owner } => {
                assert_eq!((service.as_str(), owner), ("p/control", "daemon"));
            }
            e => panic!("{e:?}"),
        }
    }
}
