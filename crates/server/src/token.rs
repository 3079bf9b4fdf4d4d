//! The access token: 128 random bits as 32 hex digits, compared in constant time.

use subtle::ConstantTimeEq;

use crate::error::ServerError;

/// The token every HTTP and WebSocket request must carry (`?token=…`).
#[derive(Clone)]
pub struct Token(String);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(…)")
    }
}

impl Token {
    /// 16 bytes from the operating system's generator, as lowercase hex.
    pub fn random() -> Result<Token, ServerError> {
        let mut bytes = [0u8; 16];
        getrandom::fill(&mut bytes).map_err(|e| ServerError::Random(e.to_string()))?;
        Ok(Token(bytes.iter().map(|b| format!("{b:02x}")).collect()))
    }

    /// A fixed token (tests).
    pub fn from_hex(hex: &str) -> Token {
        Token(hex.to_string())
    }

    /// The token's text, for the URL to print.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether `given` is the token. The comparison takes the same time wherever the first
    /// difference is (the length is not secret: every token has 32 digits).
    pub fn matches(&self, given: &str) -> bool {
        let (a, b) = (self.0.as_bytes(), given.as_bytes());
        a.len() == b.len() && bool::from(a.ct_eq(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_128_random_bits_and_only_the_token_matches() {
        let a = Token::random().unwrap();
        let b = Token::random().unwrap();
        assert_eq!(a.as_str().len(), 32);
        assert!(a.as_str().bytes().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a.as_str(), b.as_str());
        assert!(a.matches(a.as_str()));
        assert!(!a.matches(b.as_str()));
        assert!(!a.matches(""));
        assert!(!a.matches(&a.as_str()[..31]));
        assert!(!a.matches(&format!("{}0", a.as_str())));
    }
}
