//! Contact localisation (§4). Being written.
