// Tests of server/access: SHA-256 against the FIPS 180-2 vectors, the --tokens file and its
// errors, bearer authentication and reload, and what each role may do with its own, a listed
// and a stranger's session. The token files hold the published hashes of the test vectors, so
// a lookup succeeds only if Sha256Hex agrees with them.
#include "server/access.h"
#include "server/auth_throttle.h"

#include <filesystem>
#include <fstream>
#include <string>

#include "absl/strings/ascii.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/matchers.h"

namespace starref {
namespace {

using ::starref::testing::IsOk;
using ::starref::testing::StatusIs;
using ::testing::HasSubstr;

// SHA-256 of "abc", "hello" and "hello world" (FIPS 180-2 Appendix B.1; sha256sum).
constexpr char kAbc[] = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";
constexpr char kHello[] = "2cf24dba5fb0a30e26e83b2ac5b9e29e1b161e5c1fa7425e73043362938b9824";
constexpr char kHelloWorld[] = "b94d27b9934d3e08a52e52d7da7dabfac484efe37a5380ee9088f7ace2efcde9";

std::string WriteTokens(const std::string& name, const std::string& text) {
  const std::filesystem::path dir = std::filesystem::path(STARREF_BINARY_DIR) / "test-scratch" / "access";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

TEST(Sha256Hex, MatchesThePublishedTestVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), kAbc);
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1'000'000, 'a')), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // The bytes count, not a C string: an embedded NUL changes the hash.
  EXPECT_NE(Sha256Hex(std::string("abc\0", 4)), kAbc);
}

TEST(TokenTable, ReadsPrincipalsRolesAndHashesSkippingCommentsAndBlankLines) {
  const std::string path =
      WriteTokens("good.tokens", std::string("# principal role sha256(token)\n\n") + "alice writer " + kAbc + "\n" +
                                     "  bob\treader\t" + kHello + "  \n" + "# an upper-case hash is the same hash\n" +
                                     "root admin " + absl::AsciiStrToUpper(kHelloWorld) + "\n");
  const absl::StatusOr<TokenTable> table = TokenTable::Load(path);
  ASSERT_THAT(table, IsOk());
  EXPECT_EQ(table->size(), 3u);
  const std::optional<Principal> alice = table->Find("abc");
  ASSERT_TRUE(alice.has_value());
  EXPECT_EQ(alice->name, "alice");
  EXPECT_EQ(alice->role, Role::kWriter);
  ASSERT_TRUE(table->Find("hello").has_value());
  EXPECT_EQ(table->Find("hello")->name, "bob");
  EXPECT_EQ(table->Find("hello")->role, Role::kReader);
  ASSERT_TRUE(table->Find("hello world").has_value());
  EXPECT_EQ(table->Find("hello world")->role, Role::kAdmin);
  // The token is looked up by its hash; the hash itself is not a token.
  EXPECT_FALSE(table->Find(kAbc).has_value());
  EXPECT_FALSE(table->Find("ABC").has_value());
  EXPECT_FALSE(table->Find("").has_value());
}

TEST(TokenTable, ErrorsNameTheFileTheLineAndWhatIsWrong) {
  EXPECT_THAT(TokenTable::Load(std::string(STARREF_BINARY_DIR) + "/test-scratch/access/no-such.tokens"),
              StatusIs(absl::StatusCode::kNotFound, HasSubstr("cannot read")));
  const std::string two = WriteTokens("two.tokens", std::string("# c\nalice writer ") + kAbc + "\nbob reader\n");
  EXPECT_THAT(TokenTable::Load(two),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr(two + ":3: expected PRINCIPAL ROLE SHA256HEX, found 2 fields")));
  const std::string role = WriteTokens("role.tokens", std::string("alice Writer ") + kAbc + "\n");
  EXPECT_THAT(TokenTable::Load(role),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr(role + ":1: role \"Writer\"; must be reader, writer or admin")));
  const std::string short_hash = WriteTokens("short.tokens", std::string("alice writer ") + (kAbc + 1) + "\n");
  EXPECT_THAT(TokenTable::Load(short_hash),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr(":1: \"" + std::string(kAbc + 1) + "\" is not a SHA-256 in hex (64 digits)")));
  std::string not_hex = kAbc;
  not_hex[10] = 'g';
  EXPECT_THAT(TokenTable::Load(WriteTokens("nothex.tokens", "alice writer " + not_hex + "\n")),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("is not a SHA-256 in hex")));
  // One token for two principals would make the principal depend on the file's order.
  const std::string twice = WriteTokens(
      "twice.tokens", std::string("alice writer ") + kAbc + "\nbob reader " + absl::AsciiStrToUpper(kAbc) + "\n");
  EXPECT_THAT(TokenTable::Load(twice),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(twice + ":2: the same token hash twice")));
}

TEST(Authenticator, WithoutATokensFileEveryCallerIsAnAnonymousAdmin) {
  const absl::StatusOr<std::unique_ptr<Authenticator>> auth = Authenticator::Create(std::nullopt);
  ASSERT_THAT(auth, IsOk());
  EXPECT_TRUE((*auth)->open());
  EXPECT_EQ((*auth)->tokens(), 0u);
  for (const std::optional<absl::string_view> header :
       {std::optional<absl::string_view>(), std::optional<absl::string_view>("Bearer whatever")}) {
    const absl::StatusOr<Principal> p = (*auth)->Authenticate(header);
    ASSERT_THAT(p, IsOk());
    EXPECT_EQ(p->name, "anonymous");
    EXPECT_EQ(p->role, Role::kAdmin);
  }
}

TEST(Authenticator, AcceptsOnlyAKnownBearerToken) {
  const std::string path = WriteTokens("auth.tokens", std::string("alice writer ") + kAbc + "\n");
  const absl::StatusOr<std::unique_ptr<Authenticator>> auth = Authenticator::Create(path);
  ASSERT_THAT(auth, IsOk());
  const Authenticator& a = **auth;
  EXPECT_FALSE(a.open());
  EXPECT_EQ(a.tokens(), 1u);
  EXPECT_THAT(a.Authenticate(std::nullopt),
              StatusIs(absl::StatusCode::kUnauthenticated, HasSubstr("no authorization")));
  EXPECT_THAT(a.Authenticate("Basic abc"),
              StatusIs(absl::StatusCode::kUnauthenticated, HasSubstr("is not \"Bearer TOKEN\"")));
  EXPECT_THAT(a.Authenticate("Bearer hello"),
              StatusIs(absl::StatusCode::kUnauthenticated, HasSubstr("not known to this server")));
  // The scheme is case-insensitive (RFC 7235) and the token is trimmed.
  for (absl::string_view header : {"Bearer abc", "bearer abc", "BEARER  abc \t"}) {
    SCOPED_TRACE(header);
    const absl::StatusOr<Principal> p = a.Authenticate(header);
    ASSERT_THAT(p, IsOk());
    EXPECT_EQ(p->name, "alice");
    EXPECT_EQ(p->role, Role::kWriter);
  }
}

TEST(Authenticator, ReloadSwapsTheTableOnlyWhenTheNewFileParses) {
  const std::string path = WriteTokens("reload.tokens", std::string("alice writer ") + kAbc + "\n");
  absl::StatusOr<std::unique_ptr<Authenticator>> created = Authenticator::Create(path);
  ASSERT_THAT(created, IsOk());
  Authenticator* a = created->get();
  WriteTokens("reload.tokens", std::string("bob reader ") + kHello + "\nroot admin " + kHelloWorld + "\n");
  EXPECT_THAT(a->Reload(), IsOk());
  EXPECT_EQ(a->tokens(), 2u);
  EXPECT_THAT(a->Authenticate("Bearer abc"), StatusIs(absl::StatusCode::kUnauthenticated, HasSubstr("not known")));
  ASSERT_THAT(a->Authenticate("Bearer hello"), IsOk());
  // A broken edit is refused and the last good table stays in force.
  WriteTokens("reload.tokens", "bob reader nothex\n");
  EXPECT_THAT(a->Reload(), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("reload.tokens:1:")));
  EXPECT_EQ(a->tokens(), 2u);
  const absl::StatusOr<Principal> still = a->Authenticate("Bearer hello");
  ASSERT_THAT(still, IsOk());
  EXPECT_EQ(still->name, "bob");
  // And a server does not start on a broken file.
  EXPECT_THAT(Authenticator::Create(path), StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("not a SHA-256")));
}

// Alice owns the session and lists Bob as a reader; Carol is a writer and Dave a reader who are
// not listed; Root is an admin.
struct Cast {
  v1::SessionConfig config;
  Principal alice{"alice", Role::kWriter}, bob{"bob", Role::kReader}, carol{"carol", Role::kWriter},
      dave{"dave", Role::kReader}, root{"root", Role::kAdmin};
  Cast() {
    config.set_owner("alice");
    config.add_readers("erin");
    config.add_readers("bob");
  }
};

TEST(Access, TheOwnerListedReadersAndAdminsSeeASessionAndNobodyElse) {
  const Cast c;
  EXPECT_TRUE(CanSee(c.alice, c.config));
  EXPECT_TRUE(CanSee(c.bob, c.config));
  EXPECT_TRUE(CanSee(c.root, c.config));
  EXPECT_FALSE(CanSee(c.carol, c.config));
  EXPECT_FALSE(CanSee(c.dave, c.config));
  // A name that only starts like a listed one is a stranger.
  EXPECT_FALSE(CanSee(Principal{"bo", Role::kReader}, c.config));
}

TEST(Access, WritersAndAdminsCreateReadersMayNot) {
  const Cast c;
  EXPECT_THAT(CheckCanCreate(c.alice), IsOk());
  EXPECT_THAT(CheckCanCreate(c.root), IsOk());
  EXPECT_THAT(CheckCanCreate(c.bob), StatusIs(absl::StatusCode::kPermissionDenied,
                                              HasSubstr("principal bob is a reader: it may not create sessions")));
}

TEST(Access, OnlyTheOwningWriterFeedsASession) {
  const Cast c;
  EXPECT_THAT(CheckCanWrite(c.alice, c.config), IsOk());
  EXPECT_THAT(CheckCanWrite(c.bob, c.config),
              StatusIs(absl::StatusCode::kPermissionDenied,
                       HasSubstr("principal bob may read session of alice but not write to it")));
  EXPECT_THAT(CheckCanWrite(c.root, c.config),
              StatusIs(absl::StatusCode::kPermissionDenied, HasSubstr("principal root")));
  EXPECT_THAT(CheckCanWrite(c.carol, c.config),
              StatusIs(absl::StatusCode::kPermissionDenied, HasSubstr("principal carol")));
  // Alice holding a reader token reads her session but does not feed it.
  EXPECT_THAT(CheckCanWrite(Principal{"alice", Role::kReader}, c.config),
              StatusIs(absl::StatusCode::kPermissionDenied, HasSubstr("principal alice")));
  // An admin that created a session owns it.
  v1::SessionConfig own = c.config;
  own.set_owner("root");
  EXPECT_THAT(CheckCanWrite(c.root, own), IsOk());
}

TEST(Access, TheOwningWriterAndAdminsDeleteReadersAndStrangersMayNot) {
  const Cast c;
  EXPECT_THAT(CheckCanDelete(c.alice, c.config), IsOk());
  EXPECT_THAT(CheckCanDelete(c.root, c.config), IsOk());
  EXPECT_THAT(CheckCanDelete(c.bob, c.config), StatusIs(absl::StatusCode::kPermissionDenied,
                                                        HasSubstr("principal bob may not delete a session of alice")));
  EXPECT_THAT(CheckCanDelete(c.carol, c.config), StatusIs(absl::StatusCode::kPermissionDenied, HasSubstr("carol")));
  EXPECT_THAT(CheckCanDelete(Principal{"alice", Role::kReader}, c.config),
              StatusIs(absl::StatusCode::kPermissionDenied, HasSubstr("principal alice")));
}

// A clock the tests move, and the log lines kept.
class AuthThrottleTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<Authenticator>> made =
        Authenticator::Create(WriteTokens("throttle.tokens", std::string("station writer ") + kAbc + "\n"));
    ASSERT_THAT(made, IsOk());
    auth_ = std::move(*made);
    throttle_ = std::make_unique<AuthThrottle>(
        auth_.get(), AuthThrottle::Options{.burst = 5, .failures_per_second = 1},
        [this](const std::string& line) { lines_.push_back(line); }, [this] { return now_; });
  }
  absl::StatusOr<Principal> Try(absl::string_view address, absl::string_view header) {
    return throttle_->Authenticate(address, header);
  }
  std::unique_ptr<Authenticator> auth_;
  std::unique_ptr<AuthThrottle> throttle_;
  AuthThrottle::Clock::time_point now_{std::chrono::hours(1)};
  std::vector<std::string> lines_;
};

TEST_F(AuthThrottleTest, AnAddressThatFailsPastItsBurstIsRefusedWithAHintWhateverItsToken) {
  for (int i = 0; i < 5; ++i) {
    EXPECT_THAT(Try("192.0.2.7", "Bearer guess"), StatusIs(absl::StatusCode::kUnauthenticated, HasSubstr("not known")));
  }
  EXPECT_THAT(Try("192.0.2.7", "Bearer guess"),
              StatusIs(absl::StatusCode::kResourceExhausted, HasSubstr("192.0.2.7; this address is throttled; retry in 1")));
  // A right token never seen from there is refused the same way: the answer tells a guesser nothing.
  EXPECT_THAT(Try("192.0.2.7", "Bearer abc"), StatusIs(absl::StatusCode::kResourceExhausted, HasSubstr("throttled")));
  // Another address is not touched; the refill lets one more try through a second later.
  EXPECT_THAT(Try("198.51.100.1", "Bearer abc"), IsOk());
  now_ += std::chrono::seconds(1);
  EXPECT_THAT(Try("192.0.2.7", "Bearer guess"), StatusIs(absl::StatusCode::kUnauthenticated, ::testing::_));
  EXPECT_THAT(Try("192.0.2.7", "Bearer guess"), StatusIs(absl::StatusCode::kResourceExhausted, ::testing::_));
}

TEST_F(AuthThrottleTest, AStationThatWorkedFromTheAddressGoesOnDuringAnAttackFromIt) {
  ASSERT_THAT(Try("203.0.113.9", "Bearer abc"), IsOk());
  for (int i = 0; i < 50; ++i) (void)Try("203.0.113.9", "Bearer guess");
  const absl::StatusOr<Principal> station = Try("203.0.113.9", "Bearer abc");
  ASSERT_THAT(station, IsOk());
  EXPECT_EQ(station->name, "station");
  // An hour after its last success it counts as new again.
  now_ += std::chrono::minutes(61);
  for (int i = 0; i < 50; ++i) (void)Try("203.0.113.9", "Bearer guess");
  EXPECT_THAT(Try("203.0.113.9", "Bearer abc"), StatusIs(absl::StatusCode::kResourceExhausted, ::testing::_));
}

TEST_F(AuthThrottleTest, FailuresAreLoggedAtMostOnceEveryTenSecondsByCauseAndNeverWithTheToken) {
  (void)Try("192.0.2.7", "Bearer secret-guess-1");
  ASSERT_EQ(lines_.size(), 1u);
  EXPECT_THAT(lines_[0], HasSubstr("1 failed from 192.0.2.7 (1 unknown_token)"));
  for (int i = 0; i < 100; ++i) (void)Try("192.0.2.7", i % 2 ? "Basic x" : "Bearer secret-guess-2");
  (void)throttle_->Authenticate("192.0.2.7", std::nullopt);
  EXPECT_EQ(lines_.size(), 1u);
  now_ += std::chrono::seconds(10);
  (void)Try("192.0.2.7", "Bearer secret-guess-3");
  ASSERT_EQ(lines_.size(), 2u);
  // 4 tries within the burst, 96 throttled, the one without a header throttled too, then the
  // refilled try that logs.
  EXPECT_THAT(lines_[1], HasSubstr("102 failed from 192.0.2.7 (2 malformed, 97 throttled, 3 unknown_token)"));
  for (const std::string& line : lines_) EXPECT_THAT(line, ::testing::Not(HasSubstr("secret")));
}

TEST(PeerAddress, TakesTheAddressOfAGrpcPeer) {
  EXPECT_EQ(PeerAddress("ipv4:127.0.0.1:50051"), "127.0.0.1");
  EXPECT_EQ(PeerAddress("ipv6:[::1]:50051"), "::1");
  EXPECT_EQ(PeerAddress("ipv6:[2001:db8::7]:443"), "2001:db8::7");
  EXPECT_EQ(PeerAddress("unix:/run/starref.sock"), "unix:/run/starref.sock");
}

}  // namespace
}  // namespace starref
