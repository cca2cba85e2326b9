// The console's login: the configured token buys a session cookie (the page then carries a
// token of its own, derived from the session, for the requests that change state).
const form = document.getElementById("login-form");
form.addEventListener("submit", async (event) => {
  event.preventDefault();
  const token = document.getElementById("login-token").value;
  const reply = await fetch("/api/login", {
    method: "POST", headers: {"content-type": "application/json"},
    body: JSON.stringify({token}),
  });
  if (reply.ok) {
    location.href = "/";
  } else {
    document.getElementById("login-message").textContent = (await reply.json()).error;
  }
});
